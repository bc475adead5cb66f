# The laboratory of the paper's experiments (§IV-A), re-created: two bays joined by an opening.
# Work surfaces are sized for the reference robot (Go2 + X5, shoulder 0.45 m above the floor):
# benches, desk and counter 0.42-0.45 m, shelf boards at 0.4 and 0.75 m (see home_office.yaml).
name: lab
rooms:
  - {id: lab_west, box: [0.0, 0.0, 4.0, 6.0]}
  - {id: lab_east, box: [4.0, 0.0, 8.0, 6.0]}
regions:
  - {id: workbench_area, room: lab_west, box: [0.5, 4.2, 3.6, 6.0]}
  - {id: storage_area, room: lab_west, box: [0.0, 1.2, 1.4, 3.8]}
  - {id: desk_area, room: lab_east, box: [4.6, 0.0, 7.4, 1.6]}
  - {id: island_area, room: lab_east, box: [4.8, 3.0, 7.0, 5.0]}
  - {id: counter_area, room: lab_east, box: [6.6, 2.0, 8.0, 5.2]}
walls:
  - {id: south, start: [0.0, 0.0], end: [8.0, 0.0]}
  - {id: north, start: [0.0, 6.0], end: [8.0, 6.0]}
  - {id: west, start: [0.0, 0.0], end: [0.0, 6.0]}
  - {id: east, start: [8.0, 0.0], end: [8.0, 6.0]}
  - {id: partition_south, start: [4.0, 0.0], end: [4.0, 3.6]}
  - {id: partition_north, start: [4.0, 4.8], end: [4.0, 6.0]}
furniture:
  - {id: workbench, kind: table, center: [2.0, 5.55], yaw: 0.0, size: [2.0, 0.8, 0.45], region: workbench_area}
  - {id: shelf, kind: shelf, center: [0.26, 2.5], yaw: 1.5707963, size: [1.2, 0.4, 1.1], levels: [0.4, 0.75], region: storage_area}
  - {id: desk, kind: desk, center: [6.0, 0.41], yaw: 3.1415927, size: [1.6, 0.7, 0.45], region: desk_area}
  - {id: island, kind: table, center: [5.9, 4.0], yaw: 0.0, size: [1.2, 0.8, 0.42], region: island_area}
  - {id: counter, kind: counter, center: [7.64, 3.6], yaw: -1.5707963, size: [2.0, 0.6, 0.45], region: counter_area}
objects:
  - {id: orange_1, category: orange, support: workbench, xy: [1.6, 5.21]}
  - {id: apple_1, category: apple, support: workbench, xy: [2.5, 5.21]}
  - {id: mug_1, category: mug, support: desk, xy: [5.6, 0.694]}
  - {id: cup_1, category: cup, support: island, xy: [6.2, 3.66]}
  - {id: bottle_1, category: bottle, support: island, xy: [6.35, 3.66]}
  - {id: block_1, category: block, support: shelf, level: 0, xy: [0.41, 2.7]}
  - {id: can_1, category: can, support: desk, xy: [6.5, 0.70]}
containers:
  - {id: bowl_1, category: bowl, support: island, xy: [5.7, 3.71]}
  - {id: box_1, category: box, xy: [6.9, 2.2]}
robot_start: [2.0, 2.2, 0.0]
