block_names = [name for name in get_obj_names() if 'block' in name]
stack_objects_in_order(object_names=block_names)
