"""What the scenes are made of, by name: the block colours and the room's objects (foods, boxes, the
plate, distractors). Tasks (goals) and scenes (models) both read it; it imports neither."""
