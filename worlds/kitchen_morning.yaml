# A kitchen for the human_activity source's morning routine
# (worlds/morning_routine.activities.yaml): one region per named location, the floor area
# where a person stands to use the fridge, the cupboard, the drawer, the sink or the stove,
# sits at the table, or stands at the door. A tracked person's stop is at the location whose
# region contains it (else the nearest within 0.5 m; see sources/human_activity/locations.py).
format: kb-expect/world@1
name: kitchen_morning
time: 0.0
context: {phase: breakfast}
regions:
  - id: kitchen
    type: Kitchen
    box: {center: [2.5, 2.0, 1.25], size: [5.0, 4.0, 2.5]}
  - id: fridge
    type: Refrigerator
    box: {center: [0.6, 3.3, 1.0], size: [0.8, 0.8, 2.0]}
  - id: cupboard
    type: Cupboard
    box: {center: [1.8, 3.3, 1.0], size: [0.8, 0.8, 2.0]}
  - id: drawer
    type: Drawer
    box: {center: [3.0, 3.3, 1.0], size: [0.8, 0.8, 2.0]}
  - id: stove
    type: Stove
    box: {center: [4.3, 3.3, 1.0], size: [0.8, 0.8, 2.0]}
  - id: sink
    type: Sink
    box: {center: [4.3, 1.6, 1.0], size: [0.8, 0.9, 2.0]}
  - id: table
    type: Table
    box: {center: [2.2, 1.3, 1.0], size: [1.6, 1.2, 2.0]}
  - id: door
    type: Door
    box: {center: [0.4, 0.5, 1.0], size: [0.8, 0.8, 2.0]}
entities:
  - id: table_1
    type: Table
    pose: {position: [2.2, 1.3, 0.725]}
    shape: {box: {size: [1.0, 0.7, 0.05]}}
    mass: 0
agents:
  - id: person_1
    type: Person
    position: [0.4, 0.5, 0.0]
  - id: robot
    type: Robot
    pose: {position: [4.5, 0.4, 0.0]}
