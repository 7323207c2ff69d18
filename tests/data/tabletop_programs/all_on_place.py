# side by side on the place (within 6 cm of it), not in a tower: the arm is least precise high
# up close to its base, where the top side is
place_pos = get_obj_pos('$place')
block_names = [name for name in get_obj_names() if 'block' in name]
offsets = [[-0.025, -0.025], [0.025, -0.025], [-0.025, 0.025], [0.025, 0.025]]
for block_name, offset in zip(block_names, offsets):
    put_first_on_second(block_name, place_pos + np.array(offset))
