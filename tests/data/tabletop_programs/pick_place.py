put_first_on_second('$block', '$target')
