block_names = [name for name in get_obj_names() if 'block' in name]
corner_positions = get_corner_positions()
for block_name, corner_pos in zip(block_names, corner_positions):
    put_first_on_second(block_name, corner_pos)
