# The robot's whole job (both arms, moves along the rail, two weld seams).
#
# The paper's product box (product_box.yaml at 20 x 20 cells) with a fixture plate in
# front of its outer front side. The carry arm starts holding the workpiece (0.10 x 0.10
# x 0.04 m), places it on the fixture (released the margin and a little more above it),
# retreats and slides away along the rail to its park. The weld arm then unfolds at its
# park, slides in to the plane, welds the part's front foot (a seam along the rail: the
# rail joint alone at the weld speed) and a seam along the fixture up to the part (a
# straight nozzle line in the plane y = 0), and slides back to its park. The weld arm
# (0.45 + 0.40 m, its gun 0.16 m) reaches about 1 m from its shoulder, in front of the
# box's front sides only: the part is welded on the fixture, not inside the box.
name: weld job
plane:
  origin: [0.05, 0.10]
  size: [1.00, 0.90]
  rail: 0.0
grid: [20, 20]
obstacles:
  - name: outer front side
    rect: [0.35, 0.19, 0.40, 0.62]
    depth: [-0.30, 0.30]
    weight: 5.0
  - name: inner front side
    rect: [0.50, 0.19, 0.55, 0.58]
    depth: [-0.30, 0.30]
    weight: 4.0
  - name: back side
    rect: [1.00, 0.19, 1.05, 0.85]
    depth: [-0.30, 0.30]
    weight: 3.0
  - name: ceiling
    rect: [0.30, 0.85, 1.05, 1.00]
    depth: [-0.35, 0.35]
    weight: 2.0
  - name: bottom
    rect: [0.35, 0.10, 1.05, 0.19]
    depth: [-0.30, 0.30]
    weight: 1.0
  - name: fixture
    rect: [0.06, 0.10, 0.30, 0.165]
    depth: [-0.10, 0.10]
    weight: 1.0
start: [0.15, 0.40]
goal: [0.125, 0.2125]
payload:
  name: workpiece
  box: [0.10, 0.10, 0.04]
  held: true
weld:
  torch_angle_deg: -30
  seams:
    - name: back foot
      from: [0.175, -0.04, 0.165]
      to: [0.175, 0.04, 0.165]
      between: [workpiece, fixture]
    - name: fixture line
      from: [0.215, 0.0, 0.165]
      to: [0.185, 0.0, 0.165]
      torch_angle_deg: 0
      between: [workpiece, fixture]
task:
  - goal: [0.125, 0.2125]
    then: place
  - arm: carry
    goal: park
  - arm: weld
    weld: back foot
  - arm: weld
    weld: fixture line
  - arm: weld
    goal: park
