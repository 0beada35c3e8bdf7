# The paper's breakfast table: a table laid with fork, knife, jam, hazelnut spread,
# cereals, bowl and plate, in a kitchen, with the robot beside it.
format: kb-expect/world@1
name: breakfast
time: 0.0
context: {phase: breakfast}
regions:
  - id: kitchen
    type: Kitchen
    box: {center: [2.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}
  - id: fridge_inside
    type: Refrigerator
    box: {center: [3.6, 0.4, 0.9], size: [0.6, 0.6, 1.6]}
entities:
  - id: table_1
    type: Table
    pose: {position: [1.0, 1.0, 0.725]}
    shape: {box: {size: [1.2, 0.8, 0.05]}}
    mass: 0
  - id: plate_1
    type: Plate
    pose: {position: [1.0, 0.8, 0.76]}
    shape: {cylinder: {radius: 0.12, height: 0.02}}
    mass: 0.4
  - id: bowl_1
    type: Bowl
    pose: {position: [1.0, 0.8, 0.8]}
    shape: {cylinder: {radius: 0.07, height: 0.06}}
    mass: 0.25
  - id: fork_1
    type: Fork
    pose: {position: [0.84, 0.8, 0.7555]}
    shape: {box: {size: [0.02, 0.18, 0.011]}}
    mass: 0.04
  - id: knife_1
    type: Knife
    pose: {position: [1.16, 0.8, 0.7555]}
    shape: {box: {size: [0.02, 0.2, 0.011]}}
    mass: 0.05
  - id: jam_1
    type: Jam
    pose: {position: [0.9, 1.15, 0.805]}
    shape: {cylinder: {radius: 0.04, height: 0.11}}
    mass: 0.35
  - id: spread_1
    type: HazelnutSpread
    pose: {position: [1.05, 1.15, 0.805]}
    shape: {cylinder: {radius: 0.045, height: 0.11}}
    mass: 0.4
  - id: cereals_1
    type: Cereals
    pose: {position: [1.25, 1.2, 0.9]}
    shape: {box: {size: [0.19, 0.07, 0.3]}}
    mass: 0.5
agents:
  - id: robot
    type: Robot
    pose: {position: [2.2, 1.0, 0.0]}
