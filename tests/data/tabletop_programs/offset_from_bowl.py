direction = {'left': [-1, 0], 'right': [1, 0], 'top': [0, 1], 'bottom': [0, -1]}['$direction']
distance = 0.1 if '$magnitude' == 'a little' else 0.25
target_pos = get_obj_pos('$bowl') + np.array(direction) * distance
put_first_on_second('$block', target_pos)
