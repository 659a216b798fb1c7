title: Bar with a Gaussian initial velocity, 2/3 FE and 1/3 SPH (paper Table 1, mixed rows)
# FE hexahedra of 1 mm on [0, 25 mm], SPH on [23, 36 mm], overlap [23, 25 mm], nu = 0.
# The five refinements of the paper's mixed rows are SPH spacings 1:1 to 1:5 of the FE size:
#   --set parts.bar_sph.spacing=1e-3 | 5e-4 | 3.3333333333e-4 | 2.5e-4 | 2e-4 (shipped: the finest).

materials:
  concrete:
    model: elastic
    density: 2300
    young: 30 GPa
    poisson: 0.0

parts:
  bar_fe:
    kind: fe
    material: concrete
    mesh:
      box: {min: [0, 0, 0], max: ["25 mm", "5 mm", "5 mm"], cells: [25, 5, 5]}
    element: hex8_reduced
  bar_sph:
    kind: sph
    material: concrete
    region:
      box: {min: ["23 mm", 0, 0], max: ["36 mm", "5 mm", "5 mm"]}
    spacing: 0.2 mm
    smoothing: 1.0
    hourglass: 1.0
    viscosity: {linear: 0.0, quadratic: 1.5}   # as decks/bar_sph.yaml: no linear damping of the smooth wave

couplings:
  - parts: [bar_fe, bar_sph]
    overlap: {box: {min: ["23 mm", 0, 0], max: ["25 mm", "5 mm", "5 mm"]}}
    weights: {bar_sph: 0.999, bar_fe: 0.001}
    operator: h1   # the default: l2 + (element size)^2 grad:grad (docs/method.md §3); `l2` is the paper's

initial:
  - velocity: ["exp(-0.025*(x*1000 - 18)**2)", 0, 0]

time:
  end: 22 us
  safety: 0.9

output:
  fields: {every: 1 us, variables: [displacement, velocity, stress]}
  probes:
    - {name: centre, point: ["18 mm", "2.5 mm", "2.5 mm"], quantity: velocity, component: x}
  extrema:
    - {probe: centre, count: 2}

reference:
  extrema:
    centre:
      - {time: 9.968 us,  value: 1.0, rtol_time: 0.01, rtol_value: 0.015}
      - {time: 19.936 us, value: 1.0, rtol_time: 0.01, rtol_value: 0.015}
