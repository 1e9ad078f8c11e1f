# IsTarget(?target: target) — the object is one of the target regions on the table.
def holds(state, objects):
    target, = objects
    # Which objects are targets is what their type says; no feature or image is needed.
    return target.type == _target_type
