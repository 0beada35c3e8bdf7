# The world of the bag tests: a kitchen with a table and a cup, a hallway with the front
# door, a robot and two people.
format: kb-expect/world@1
name: bag_home
time: 0.0
context: {phase: day}
regions:
  - id: kitchen
    type: Kitchen
    box: {center: [2.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}
  - id: hallway
    type: Hallway
    box: {center: [5.0, 1.5, 1.25], size: [2.0, 3.0, 2.5]}
entities:
  - id: table_1
    type: Table
    pose: {position: [1.0, 1.0, 0.725]}
    shape: {box: {size: [1.2, 0.8, 0.05]}}
    mass: 0
  - id: cup_1
    type: Cup
    pose: {position: [1.0, 1.0, 0.80]}
    shape: {cylinder: {radius: 0.04, height: 0.10}}
    mass: 0.2
  - id: front_door
    type: Door
    pose: {position: [6.0, 1.5, 1.0]}
    shape: {box: {size: [0.05, 0.9, 2.0]}}
    mass: 0
    state: {open: false, locked: true}
agents:
  - id: robot
    type: Robot
    position: [0.5, 0.5, 0.0]
  - id: person_1
    type: Person
    position: [3.0, 2.0, 0.0]
  - id: person_2
    type: Person
    position: [3.5, 2.0, 0.0]
