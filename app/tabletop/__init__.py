"""The simulated tabletop (issue 5): a headless PyBullet scene, the CaP robot API, the task
suite and the one entry point the worker calls.

    env.py         the scene: Panda arm, suction gripper, blocks, bowls; reset by restoreState
    scene.py       scene specs and the seeded sampler (CaP's spacing rules)
    primitives.py  the robot API (get_obj_pos, put_first_on_second, ... and the fgen helpers)
    lmp.py         runs a robot program: child programs and fgen through child_llm, time budget
    tasks.py       8 seen + 6 unseen templates, attribute splits, feasibility, success checks
    render.py      small PNGs with the TinyRenderer
    runner.py      run_episode(code, scene=..., task=..., child_llm=...) -> result dict
    cap_format.py  CaP's "objects = [...]\\n# instruction." queries and prompt files

A sandbox's warm parent calls ``app.tabletop.preload()`` once, before forking; children then
call ``app.tabletop.runner.run_episode``. Importing this package imports nothing heavy.
"""


def preload():
    """Build this process's scene and warm everything an episode needs (see runner.preload)."""
    from app.tabletop.runner import preload as _preload

    return _preload()
