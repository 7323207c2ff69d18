corner_positions = get_corner_positions()
distances = np.linalg.norm(corner_positions - get_obj_pos('$bowl'), axis=1)
idx = np.argmin(distances) if '$distance' == 'closest' else np.argmax(distances)
put_first_on_second('$block', corner_positions[idx])
