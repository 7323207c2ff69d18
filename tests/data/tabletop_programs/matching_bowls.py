obj_names = get_obj_names()
for block_name in [name for name in obj_names if 'block' in name]:
    bowl_name = block_name.replace('block', 'bowl')
    if bowl_name in obj_names:
        put_first_on_second(block_name, bowl_name)
