block_names = [name for name in get_obj_names() if 'block' in name]
block_positions = get_obj_positions_np(block_names)
distances = np.linalg.norm(block_positions - get_obj_pos('$bowl'), axis=1)
idx = np.argmin(distances) if '$distance' == 'closest' else np.argmax(distances)
put_first_on_second(block_names[idx], '$place')
