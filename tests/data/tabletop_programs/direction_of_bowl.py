direction = {'left': [-1, 0], 'right': [1, 0], 'top': [0, 1], 'bottom': [0, -1]}['$direction']
bowl_pos = get_obj_pos('$bowl')
block_names = [name for name in get_obj_names() if 'block' in name]
offsets = [np.dot(get_obj_pos(name) - bowl_pos, direction) for name in block_names]
put_first_on_second(block_names[int(np.argmax(offsets))], '$place')
