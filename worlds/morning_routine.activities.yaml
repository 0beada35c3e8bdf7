# The activity model of a morning routine in a kitchen, after the paper's real-world
# evaluation (Karg & Kirsch, section 4.2): ten activities, each a sequence of visits to
# named locations with dwell times in seconds, and the transitions between them.
# Read by the human_activity source (sources/human_activity/model.py documents the format).
# A drink is sometimes made between preparing a meal and eating it: a prepared meal is
# followed by a drink with P = 0.1, and a drink by a meal already prepared with 0.15.
format: kb-expect/activities@1
name: morning_routine
locations: [fridge, cupboard, drawer, table, sink, stove, door]
detection: {accuracy: 0.9}
skip: 0.05
start: {prepare_drink: 0.6, drink_water: 0.4}
activities:
  prepare_drink:              # a mug from the cupboard, coffee on the stove
    steps:
      - {location: cupboard, dwell: {mean: 8, sd: 3}}
      - {location: stove, dwell: {mean: 45, sd: 12}}
    next: {prepare_cereals: 0.3, prepare_bread: 0.3, prepare_curd_cheese: 0.25,
           eat_cereals: 0.05, eat_curd_cheese: 0.05, eat_bread: 0.05}
  drink_water:                # a glass from the cupboard, water at the sink
    steps:
      - {location: cupboard, dwell: {mean: 6, sd: 2}}
      - {location: sink, dwell: {mean: 12, sd: 4}}
    next: {prepare_cereals: 0.3, prepare_bread: 0.3, prepare_curd_cheese: 0.15,
           clean_table: 0.1, eat_cereals: 0.05, eat_curd_cheese: 0.05, eat_bread: 0.05}
  prepare_cereals:            # bowl and cereals, milk, a spoon
    steps:
      - {location: cupboard, dwell: {mean: 10, sd: 3}}
      - {location: fridge, dwell: {mean: 8, sd: 3}}
      - {location: drawer, dwell: {mean: 5, sd: 2}}
    next: {eat_cereals: 0.9, prepare_drink: 0.06, drink_water: 0.04}
  eat_cereals:
    steps:
      - {location: table, dwell: {mean: 240, sd: 60}}
    next: {clean_table: 0.8, drink_water: 0.2}
  prepare_curd_cheese:        # curd cheese, a spoon, a bowl
    steps:
      - {location: fridge, dwell: {mean: 10, sd: 3}}
      - {location: drawer, dwell: {mean: 5, sd: 2}}
      - {location: cupboard, dwell: {mean: 8, sd: 3}}
    next: {eat_curd_cheese: 0.9, prepare_drink: 0.06, drink_water: 0.04}
  eat_curd_cheese:
    steps:
      - {location: table, dwell: {mean: 200, sd: 50}}
    next: {clean_table: 0.8, drink_water: 0.2}
  prepare_bread:              # bread, a knife, butter
    steps:
      - {location: cupboard, dwell: {mean: 12, sd: 4}}
      - {location: drawer, dwell: {mean: 6, sd: 2}}
      - {location: fridge, dwell: {mean: 10, sd: 3}}
    next: {eat_bread: 0.9, prepare_drink: 0.06, drink_water: 0.04}
  eat_bread:
    steps:
      - {location: table, dwell: {mean: 300, sd: 70}}
    next: {clean_table: 0.8, drink_water: 0.2}
  clean_table:                # food back in the fridge, dishes to the sink, wipe the table
    steps:
      - {location: fridge, dwell: {mean: 8, sd: 3}}
      - {location: sink, dwell: {mean: 20, sd: 6}}
      - {location: table, dwell: {mean: 30, sd: 10}}
    next: {prepare_for_work: 1.0}
  prepare_for_work:           # keys from the drawer, out of the door
    steps:
      - {location: drawer, dwell: {mean: 6, sd: 2}}
      - {location: door, dwell: {mean: 20, sd: 6}}
    next: {end: 1.0}
