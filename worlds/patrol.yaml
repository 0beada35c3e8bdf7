# An apartment at night, patrolled by the robot: hallway, living room with a TV, bedroom,
# and a locked front door. The resident sleeps in the bedroom.
format: kb-expect/world@1
name: patrol
time: 0.0
context: {phase: night}
regions:
  - id: hallway
    type: Hallway
    box: {center: [1.0, 1.5, 1.25], size: [2.0, 3.0, 2.5]}
  - id: living_room
    type: LivingRoom
    box: {center: [4.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}
  - id: bedroom
    type: Bedroom
    box: {center: [4.0, 5.0, 1.25], size: [4.0, 4.0, 2.5]}
  - id: outside
    type: Outside
    box: {center: [-5.0, 1.5, 1.25], size: [10.0, 10.0, 2.5]}
entities:
  - id: front_door
    type: Door
    pose: {position: [0.0, 1.5, 1.0]}
    shape: {box: {size: [0.05, 0.9, 2.0]}}
    mass: 0
    state: {open: false, locked: true}
  - id: tv_stand
    type: Table
    pose: {position: [5.5, 0.4, 0.25]}
    shape: {box: {size: [1.2, 0.4, 0.5]}}
    mass: 0
  - id: tv_1
    type: TV
    pose: {position: [5.5, 0.4, 0.8]}
    shape: {box: {size: [1.0, 0.1, 0.6]}}
    mass: 12.0
agents:
  - id: resident
    type: Person
    position: [4.5, 5.5, 0.0]
  - id: robot
    type: Robot
    position: [1.0, 1.0, 0.0]
