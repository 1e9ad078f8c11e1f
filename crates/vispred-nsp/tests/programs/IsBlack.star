# IsBlack(?block: block) — the block is black.
def _IsBlack_NSP_holds(state: State, objects: Sequence[Object]) -> bool:
    block, = objects
    block_id = block.id_name
    attention_image = state.crop_to_objects([block])
    return state.evaluate_simple_assertion(f"{block_id} is black.", attention_image)
