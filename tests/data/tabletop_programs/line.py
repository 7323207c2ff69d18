block_names = [name for name in get_obj_names() if 'block' in name]
block_positions = get_obj_positions_np(block_names)
kind = '$line'
candidates = []
for offset in np.linspace(-0.18, 0.18, 13):
    if kind == 'horizontal':
        candidates.append(make_line(start=[-0.2, -0.5 + offset], end=[0.2, -0.5 + offset]))
    elif kind == 'vertical':
        candidates.append(make_line(start=[offset, -0.7], end=[offset, -0.3]))
    else:
        center_x = offset / 2
        for slope in [1, -1]:
            candidates.append(make_line(start=[center_x - 0.15, -0.5 - 0.15 * slope],
                                        end=[center_x + 0.15, -0.5 + 0.15 * slope]))
# the line that keeps farthest from the blocks, so no target spot is taken
clearances = [min(line.distance(Point(pos)) for pos in block_positions) for line in candidates]
line = candidates[int(np.argmax(clearances))]
points = interpolate_pts_on_line(line=line, n=len(block_names))
for block_name, point in zip(block_names, points):
    put_first_on_second(block_name, point)
