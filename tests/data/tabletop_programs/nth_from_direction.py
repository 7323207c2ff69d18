direction = {'left': [-1, 0], 'right': [1, 0], 'top': [0, 1], 'bottom': [0, -1]}['$direction']
block_names = [name for name in get_obj_names() if 'block' in name]
scores = [np.dot(get_obj_pos(name), direction) for name in block_names]
order = np.argsort(scores)[::-1]
nth = ['first', 'second', 'third', 'fourth'].index('$nth')
put_first_on_second(block_names[order[nth]], '$place')
