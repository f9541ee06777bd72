"""Tasks: goal, instruction ↔ parameters, success from ground truth, episode time limit; one module per scene.

``tabletop.py`` (pick_place, stack_in_order; paper 5.1) and ``room.py`` (obstacle_avoidance, move_box,
prepare_food; 5.2.1, B.3). A scene makes its task in ``Scene.make_task``.
"""
