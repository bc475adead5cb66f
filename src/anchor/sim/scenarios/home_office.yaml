# The home office of the paper's experiments (§IV-A), re-created: an office and a living/kitchen
# room joined by a door.
# Furniture is sized for the reference robot, a Go2 quadruped whose X5 arm's shoulder sits 0.45 m
# above the floor and whose arm base is over the chassis centre, 0.40 m (footprint radius) behind
# its bumper: it works on low surfaces (coffee and side tables, a low desk and cabinet, 0.40-0.45 m;
# bookshelf boards at 0.38 and 0.75 m). The operable region of the shipped shell (mu >= 0.3) ends
# about 0.74 m above the floor and, 0.45-0.5 m out from the arm base, about 0.55 m above it, so
# 0.72-0.9 m desks and counters would leave every target out of reach of any base pose.
name: home_office
rooms:
  - {id: office, box: [0.0, 0.0, 5.0, 4.5]}
  - {id: living, box: [5.0, 0.0, 10.0, 4.5]}
regions:
  - {id: desk_area, room: office, box: [0.8, 3.0, 3.4, 4.5]}
  - {id: bookshelf_area, room: office, box: [0.0, 0.6, 1.3, 2.6]}
  - {id: side_table_area, room: office, box: [3.6, 0.0, 5.0, 1.4]}
  - {id: lounge_area, room: living, box: [6.6, 1.4, 8.6, 3.0]}
  - {id: dining_area, room: living, box: [6.0, 3.2, 8.0, 4.5]}
  - {id: kitchen_area, room: living, box: [8.8, 1.0, 10.0, 4.0]}
walls:
  - {id: south, start: [0.0, 0.0], end: [10.0, 0.0]}
  - {id: north, start: [0.0, 4.5], end: [10.0, 4.5]}
  - {id: west, start: [0.0, 0.0], end: [0.0, 4.5]}
  - {id: east, start: [10.0, 0.0], end: [10.0, 4.5]}
  - {id: door_south, start: [5.0, 0.0], end: [5.0, 1.5]}
  - {id: door_north, start: [5.0, 2.6], end: [5.0, 4.5]}
furniture:
  - {id: desk, kind: desk, center: [2.0, 4.1], yaw: 0.0, size: [1.6, 0.7, 0.45], region: desk_area}
  - {id: bookshelf, kind: shelf, center: [0.26, 1.6], yaw: 1.5707963, size: [1.0, 0.4, 1.1], levels: [0.38, 0.75], region: bookshelf_area}
  - {id: side_table, kind: table, center: [4.3, 0.36], yaw: 3.1415927, size: [0.9, 0.6, 0.45], region: side_table_area}
  - {id: coffee_table, kind: table, center: [7.6, 2.2], yaw: 0.0, size: [1.2, 0.6, 0.40], region: lounge_area}
  - {id: dining_table, kind: table, center: [7.0, 4.04], yaw: 0.0, size: [1.4, 0.8, 0.45], region: dining_area}
  - {id: kitchen_counter, kind: counter, center: [9.64, 2.5], yaw: -1.5707963, size: [2.4, 0.6, 0.45], region: kitchen_area}
objects:
  - {id: orange_1, category: orange, support: side_table, xy: [4.1, 0.597]}
  - {id: apple_1, category: apple, support: dining_table, xy: [6.8, 3.70]}
  - {id: mug_1, category: mug, support: desk, xy: [1.6, 3.82]}
  - {id: bottle_1, category: bottle, support: coffee_table, xy: [8.05, 1.96]}
  - {id: block_1, category: block, support: bookshelf, level: 0, xy: [0.41, 1.4]}
  - {id: cup_1, category: cup, support: coffee_table, xy: [7.3, 1.96]}
  - {id: can_1, category: can, support: kitchen_counter, xy: [9.40, 3.1]}
containers:
  - {id: bowl_1, category: bowl, support: coffee_table, xy: [7.7, 2.01]}
  - {id: basket_1, category: basket, xy: [9.5, 0.5]}
robot_start: [2.0, 1.6, 0.0]
