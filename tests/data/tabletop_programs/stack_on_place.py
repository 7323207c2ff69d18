place_pos = get_obj_pos('$place')
for block_name in [name for name in get_obj_names() if 'block' in name]:
    put_first_on_second(block_name, place_pos)
