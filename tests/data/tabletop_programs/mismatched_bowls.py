obj_names = get_obj_names()
block_names = [name for name in obj_names if 'block' in name]
bowl_names = [name for name in obj_names if 'bowl' in name]
for i, block_name in enumerate(block_names):
    other_color = block_names[(i + 1) % len(block_names)].split(' ')[0]
    put_first_on_second(block_name, other_color + ' bowl')
