# Imported from iai_room_v1.owl by `kb-expect import-map`:
# regenerate it rather than editing by hand.
# See kb_expect/io/semantic_map.py for the conventions: translation = box centre,
# quaternion x y z w, box depth/width/height along local x/y/z; storage places
# are hollow boxes with a region <id>_inside.
format: kb-expect/world@1
name: iai_kitchen
types:
  Handle: [Fixture]
  Wall: [Fixture]
regions:
  - id: kitchen
    type: Kitchen
    box: {center: [-1.5, 0.66, 1.25], size: [6.66, 5.03, 2.5]}
  - id: drawer_fridge_lower_inside
    type: Drawer
    box: {center: [1.4, -1.05, 0.32], size: [0.46, 0.55, 0.32]}
  - id: drawer_fridge_upper_inside
    type: Refrigerator
    box: {center: [1.4, -1.05, 0.99], size: [0.46, 0.55, 0.93]}
  - id: drawer_island_left_lower_inside
    type: Drawer
    box: {center: [-1.1, 0.91, 0.25], size: [0.46, 0.56, 0.25]}
  - id: drawer_island_left_upper_inside
    type: Drawer
    box: {center: [-1.1, 0.91, 0.54], size: [0.46, 0.56, 0.25]}
  - id: drawer_island_middle_lower_inside
    type: Drawer
    box: {center: [-1.1, 1.71, 0.25], size: [0.46, 0.95, 0.25]}
  - id: drawer_island_middle_upper_inside
    type: Drawer
    box: {center: [-1.1, 1.71, 0.54], size: [0.46, 0.95, 0.25]}
  - id: drawer_island_right_lower_inside
    type: Drawer
    box: {center: [-1.1, 2.51, 0.25], size: [0.46, 0.56, 0.25]}
  - id: drawer_island_right_upper_inside
    type: Drawer
    box: {center: [-1.1, 2.51, 0.54], size: [0.46, 0.56, 0.25]}
  - id: drawer_oven_left_inside
    type: Drawer
    box: {center: [1.4, 2.36, 0.81], size: [0.46, 0.25, 1.28]}
  - id: drawer_oven_lower_inside
    type: Drawer
    box: {center: [1.4, 1.88, 0.44], size: [0.46, 0.55, 0.54]}
  - id: drawer_oven_middle_inside
    type: Drawer
    box: {center: [1.4, 1.88, 0.79], size: [0.46, 0.55, 0.1]}
  - id: drawer_oven_right_inside
    type: Drawer
    box: {center: [1.4, 1.46, 0.81], size: [0.46, 0.25, 1.28]}
  - id: drawer_sinkblock_dishwasher_inside
    type: Dishwasher
    box: {center: [1.4, 0.2, 0.46], size: [0.46, 0.55, 0.68]}
  - id: drawer_sinkblock_lower_inside
    type: Drawer
    box: {center: [1.4, 0.9, 0.24], size: [0.46, 0.76, 0.25]}
  - id: drawer_sinkblock_middle_inside
    type: Drawer
    box: {center: [1.4, 0.9, 0.53], size: [0.46, 0.76, 0.25]}
  - id: drawer_sinkblock_trash_inside
    type: Drawer
    box: {center: [1.4, -0.4, 0.38], size: [0.46, 0.55, 0.53]}
  - id: drawer_sinkblock_upper_inside
    type: Drawer
    box: {center: [1.4, 0.9, 0.75], size: [0.46, 0.76, 0.1]}
  - id: kitchen_island_inside
    type: Cupboard
    box: {center: [-1.05289, 1.656244, 0.425], size: [0.76, 2.41, 0.81]}
  - id: kitchen_sink_block_inside
    type: Cupboard
    box: {center: [1.51594, 0.30313, 0.425], size: [0.54, 2.02, 0.81]}
  - id: pancake_table_inside
    type: Cupboard
    box: {center: [-1.05289, -0.45, 0.36], size: [0.76, 1.56, 0.68]}
entities:
  - id: drawer_fridge_lower
    type: Drawer
    pose: {position: [1.4, -1.05, 0.32]}
    parts:
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, -0.17]}}
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, 0.17]}}
      - {shape: {box: {size: [0.02, 0.59, 0.32]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.59, 0.32]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.32]}}, pose: {position: [0.0, -0.285, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.32]}}, pose: {position: [0.0, 0.285, 0.0]}}
    mass: 0
  - id: drawer_fridge_lower_handle
    type: Handle
    pose: {position: [1.12, -1.05, 0.45]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_fridge_upper
    type: Refrigerator
    pose: {position: [1.4, -1.05, 0.99]}
    parts:
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, -0.475]}}
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, 0.475]}}
      - {shape: {box: {size: [0.02, 0.59, 0.93]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.59, 0.93]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.93]}}, pose: {position: [0.0, -0.285, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.93]}}, pose: {position: [0.0, 0.285, 0.0]}}
    mass: 0
  - id: drawer_fridge_upper_door
    type: Door
    pose: {position: [1.125, 0.2, 0.46]}
    shape: {box: {size: [0.05, 0.59, 0.72]}}
    mass: 0
  - id: drawer_fridge_upper_handle
    type: Handle
    pose: {position: [1.12, -0.71, 0.95], orientation: [0.707107, 0.0, 0.0, 0.707107]}
    shape: {box: {size: [0.07, 0.85, 0.01]}}
    mass: 0
  - id: drawer_island_left_lower
    type: Drawer
    pose: {position: [-1.1, 0.91, 0.25]}
    parts:
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.29, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.29, 0.0]}}
    mass: 0
  - id: drawer_island_left_lower_handle
    type: Handle
    pose: {position: [-0.82, 0.91, 0.34]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_island_left_upper
    type: Drawer
    pose: {position: [-1.1, 0.91, 0.54]}
    parts:
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.29, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.29, 0.0]}}
    mass: 0
  - id: drawer_island_left_upper_handle
    type: Handle
    pose: {position: [-0.82, 0.91, 0.63]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_island_middle_lower
    type: Drawer
    pose: {position: [-1.1, 1.71, 0.25]}
    parts:
      - {shape: {box: {size: [0.5, 0.99, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.99, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.99, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.99, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.485, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.485, 0.0]}}
    mass: 0
  - id: drawer_island_middle_lower_handle
    type: Handle
    pose: {position: [-0.82, 1.71, 0.34]}
    shape: {box: {size: [0.07, 0.9, 0.01]}}
    mass: 0
  - id: drawer_island_middle_upper
    type: Drawer
    pose: {position: [-1.1, 1.71, 0.54]}
    parts:
      - {shape: {box: {size: [0.5, 0.99, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.99, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.99, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.99, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.485, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.485, 0.0]}}
    mass: 0
  - id: drawer_island_middle_upper_handle
    type: Handle
    pose: {position: [-0.82, 1.71, 0.63]}
    shape: {box: {size: [0.07, 0.9, 0.01]}}
    mass: 0
  - id: drawer_island_right_lower
    type: Drawer
    pose: {position: [-1.1, 2.51, 0.25]}
    parts:
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.29, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.29, 0.0]}}
    mass: 0
  - id: drawer_island_right_lower_handle
    type: Handle
    pose: {position: [-0.82, 2.51, 0.34]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_island_right_upper
    type: Drawer
    pose: {position: [-1.1, 2.51, 0.54]}
    parts:
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.6, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.6, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.29, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.29, 0.0]}}
    mass: 0
  - id: drawer_island_right_upper_handle
    type: Handle
    pose: {position: [-0.82, 2.51, 0.63]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_oven_left
    type: Drawer
    pose: {position: [1.4, 2.36, 0.81]}
    parts:
      - {shape: {box: {size: [0.5, 0.29, 0.02]}}, pose: {position: [0.0, 0.0, -0.65]}}
      - {shape: {box: {size: [0.5, 0.29, 0.02]}}, pose: {position: [0.0, 0.0, 0.65]}}
      - {shape: {box: {size: [0.02, 0.29, 1.28]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.29, 1.28]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 1.28]}}, pose: {position: [0.0, -0.135, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 1.28]}}, pose: {position: [0.0, 0.135, 0.0]}}
    mass: 0
  - id: drawer_oven_left_handle
    type: Handle
    pose: {position: [1.12, 2.36, 0.81], orientation: [0.707107, 0.0, 0.0, 0.707107]}
    shape: {box: {size: [0.07, 1.24, 0.01]}}
    mass: 0
  - id: drawer_oven_lower
    type: Drawer
    pose: {position: [1.4, 1.88, 0.44]}
    parts:
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, -0.28]}}
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, 0.28]}}
      - {shape: {box: {size: [0.02, 0.59, 0.54]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.59, 0.54]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.54]}}, pose: {position: [0.0, -0.285, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.54]}}, pose: {position: [0.0, 0.285, 0.0]}}
    mass: 0
  - id: drawer_oven_lower_handle
    type: Handle
    pose: {position: [1.12, 1.88, 0.67]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_oven_middle
    type: Drawer
    pose: {position: [1.4, 1.88, 0.79]}
    parts:
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, -0.06]}}
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, 0.06]}}
      - {shape: {box: {size: [0.02, 0.59, 0.1]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.59, 0.1]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.1]}}, pose: {position: [0.0, -0.285, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.1]}}, pose: {position: [0.0, 0.285, 0.0]}}
    mass: 0
  - id: drawer_oven_middle_handle
    type: Handle
    pose: {position: [1.12, 1.88, 0.82]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_oven_right
    type: Drawer
    pose: {position: [1.4, 1.46, 0.81]}
    parts:
      - {shape: {box: {size: [0.5, 0.29, 0.02]}}, pose: {position: [0.0, 0.0, -0.65]}}
      - {shape: {box: {size: [0.5, 0.29, 0.02]}}, pose: {position: [0.0, 0.0, 0.65]}}
      - {shape: {box: {size: [0.02, 0.29, 1.28]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.29, 1.28]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 1.28]}}, pose: {position: [0.0, -0.135, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 1.28]}}, pose: {position: [0.0, 0.135, 0.0]}}
    mass: 0
  - id: drawer_oven_right_handle
    type: Handle
    pose: {position: [1.12, 1.46, 0.81], orientation: [0.707107, 0.0, 0.0, 0.707107]}
    shape: {box: {size: [0.07, 1.24, 0.01]}}
    mass: 0
  - id: drawer_oven_upper
    type: Stove
    pose: {position: [1.4, 1.88, 1.12]}
    shape: {box: {size: [0.5, 0.59, 0.48]}}
    mass: 0
  - id: drawer_oven_upper_door
    type: Door
    pose: {position: [1.125, 0.2, 0.46]}
    shape: {box: {size: [0.05, 0.59, 0.72]}}
    mass: 0
  - id: drawer_oven_upper_handle
    type: Handle
    pose: {position: [1.14, 1.88, 1.11]}
    shape: {box: {size: [0.04, 0.28, 0.03]}}
    mass: 0
  - id: drawer_sinkblock_dishwasher
    type: Dishwasher
    pose: {position: [1.4, 0.2, 0.46]}
    parts:
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, -0.35]}}
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, 0.35]}}
      - {shape: {box: {size: [0.02, 0.59, 0.68]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.59, 0.68]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.68]}}, pose: {position: [0.0, -0.285, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.68]}}, pose: {position: [0.0, 0.285, 0.0]}}
    mass: 0
  - id: drawer_sinkblock_dishwasher_door
    type: Door
    pose: {position: [1.125, 0.2, 0.46]}
    shape: {box: {size: [0.05, 0.59, 0.72]}}
    mass: 0
  - id: drawer_sinkblock_dishwasher_handle
    type: Handle
    pose: {position: [1.12, 0.2, 0.78]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_sinkblock_lower
    type: Drawer
    pose: {position: [1.4, 0.9, 0.24]}
    parts:
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.8, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.8, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.39, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.39, 0.0]}}
    mass: 0
  - id: drawer_sinkblock_lower_handle
    type: Handle
    pose: {position: [1.12, 0.9, 0.35]}
    shape: {box: {size: [0.07, 0.7, 0.01]}}
    mass: 0
  - id: drawer_sinkblock_middle
    type: Drawer
    pose: {position: [1.4, 0.9, 0.53]}
    parts:
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, -0.135]}}
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, 0.135]}}
      - {shape: {box: {size: [0.02, 0.8, 0.25]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.8, 0.25]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, -0.39, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.25]}}, pose: {position: [0.0, 0.39, 0.0]}}
    mass: 0
  - id: drawer_sinkblock_middle_handle
    type: Handle
    pose: {position: [1.12, 0.9, 0.64]}
    shape: {box: {size: [0.07, 0.7, 0.01]}}
    mass: 0
  - id: drawer_sinkblock_trash
    type: Drawer
    pose: {position: [1.4, -0.4, 0.38]}
    parts:
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, -0.275]}}
      - {shape: {box: {size: [0.5, 0.59, 0.02]}}, pose: {position: [0.0, 0.0, 0.275]}}
      - {shape: {box: {size: [0.02, 0.59, 0.53]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.59, 0.53]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.53]}}, pose: {position: [0.0, -0.285, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.53]}}, pose: {position: [0.0, 0.285, 0.0]}}
    mass: 0
  - id: drawer_sinkblock_trash_handle
    type: Handle
    pose: {position: [1.12, -0.4, 0.63]}
    shape: {box: {size: [0.07, 0.5, 0.01]}}
    mass: 0
  - id: drawer_sinkblock_upper
    type: Drawer
    pose: {position: [1.4, 0.9, 0.75]}
    parts:
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, -0.06]}}
      - {shape: {box: {size: [0.5, 0.8, 0.02]}}, pose: {position: [0.0, 0.0, 0.06]}}
      - {shape: {box: {size: [0.02, 0.8, 0.1]}}, pose: {position: [-0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 0.8, 0.1]}}, pose: {position: [0.24, 0.0, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.1]}}, pose: {position: [0.0, -0.39, 0.0]}}
      - {shape: {box: {size: [0.46, 0.02, 0.1]}}, pose: {position: [0.0, 0.39, 0.0]}}
    mass: 0
  - id: drawer_sinkblock_upper_handle
    type: Handle
    pose: {position: [1.12, 0.9, 0.78]}
    shape: {box: {size: [0.07, 0.7, 0.01]}}
    mass: 0
  - id: kitchen_island
    type: Cupboard
    pose: {position: [-1.05289, 1.656244, 0.425]}
    parts:
      - {shape: {box: {size: [0.8, 2.45, 0.02]}}, pose: {position: [0.0, 0.0, -0.415]}}
      - {shape: {box: {size: [0.8, 2.45, 0.02]}}, pose: {position: [0.0, 0.0, 0.415]}}
      - {shape: {box: {size: [0.02, 2.45, 0.81]}}, pose: {position: [-0.39, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 2.45, 0.81]}}, pose: {position: [0.39, 0.0, 0.0]}}
      - {shape: {box: {size: [0.76, 0.02, 0.81]}}, pose: {position: [0.0, -1.215, 0.0]}}
      - {shape: {box: {size: [0.76, 0.02, 0.81]}}, pose: {position: [0.0, 1.215, 0.0]}}
    mass: 0
  - id: kitchen_island_counter_top
    type: Counter
    pose: {position: [-1.05289, 1.656244, 0.85]}
    shape: {box: {size: [0.8, 2.45, 0.05]}}
    mass: 0
  - id: kitchen_sink_block
    type: Cupboard
    pose: {position: [1.51594, 0.30313, 0.425]}
    parts:
      - {shape: {box: {size: [0.58, 2.06, 0.02]}}, pose: {position: [0.0, 0.0, -0.415]}}
      - {shape: {box: {size: [0.58, 2.06, 0.02]}}, pose: {position: [0.0, 0.0, 0.415]}}
      - {shape: {box: {size: [0.02, 2.06, 0.81]}}, pose: {position: [-0.28, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 2.06, 0.81]}}, pose: {position: [0.28, 0.0, 0.0]}}
      - {shape: {box: {size: [0.54, 0.02, 0.81]}}, pose: {position: [0.0, -1.02, 0.0]}}
      - {shape: {box: {size: [0.54, 0.02, 0.81]}}, pose: {position: [0.0, 1.02, 0.0]}}
    mass: 0
  - id: kitchen_sink_block_counter_top
    type: Counter
    pose: {position: [1.51594, 0.30313, 0.85]}
    shape: {box: {size: [0.58, 2.06, 0.05]}}
    mass: 0
  - id: kitchen_wall_east_1
    type: Wall
    pose: {position: [1.3, -1.82, 1.0], orientation: [0.0, 0.0, 0.707107, 0.707107]}
    shape: {box: {size: [0.01, 1.0, 2.0]}}
    mass: 0
  - id: kitchen_wall_east_2
    type: Wall
    pose: {position: [-2.4, -1.85, 0.37], orientation: [0.0, 0.0, 0.707107, 0.707107]}
    shape: {box: {size: [0.01, 4.81, 0.74]}}
    mass: 0
  - id: kitchen_wall_north
    type: Wall
    pose: {position: [1.82, 0.65, 1.0]}
    shape: {box: {size: [0.01, 4.96, 2.0]}}
    mass: 0
  - id: kitchen_wall_south
    type: Wall
    pose: {position: [-4.82, 1.13, 0.37]}
    shape: {box: {size: [0.01, 4.05, 0.74]}}
    mass: 0
  - id: kitchen_wall_west
    type: Wall
    pose: {position: [-1.5, 3.17, 1.0], orientation: [0.0, 0.0, 0.707107, 0.707107]}
    shape: {box: {size: [0.01, 6.66, 2.0]}}
    mass: 0
  - id: pancake_table
    type: Cupboard
    pose: {position: [-1.05289, -0.45, 0.36]}
    parts:
      - {shape: {box: {size: [0.8, 1.6, 0.02]}}, pose: {position: [0.0, 0.0, -0.35]}}
      - {shape: {box: {size: [0.8, 1.6, 0.02]}}, pose: {position: [0.0, 0.0, 0.35]}}
      - {shape: {box: {size: [0.02, 1.6, 0.68]}}, pose: {position: [-0.39, 0.0, 0.0]}}
      - {shape: {box: {size: [0.02, 1.6, 0.68]}}, pose: {position: [0.39, 0.0, 0.0]}}
      - {shape: {box: {size: [0.76, 0.02, 0.68]}}, pose: {position: [0.0, -0.79, 0.0]}}
      - {shape: {box: {size: [0.76, 0.02, 0.68]}}, pose: {position: [0.0, 0.79, 0.0]}}
    mass: 0
