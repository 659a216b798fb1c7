title: "Cantilever under a 3 N dead step force (linear range), FE only, checked against beam theory"
# The beam of beam_fe.yaml (36 x 5 x 5 mm, E 30 GPa, nu 0.22, rho 2300, compressible neo-Hookean
# as there: at 3 N its tip history is St Venant-Kirchhoff's to 3e-9 relative, every component
# fixed on x = 0, hex8_full 5 x 5 x 72 for the reasons given there) with 3 N instead of 3000 N:
# the tip deflection is 30 um, so the response is linear. From the step response u(t) of the probe
# (benchmarks/beam.py, arlequin.beam_analysis.first_period_and_static): the first bending
# frequency (period of the fitted first mode) and the static tip deflection (the mean about which
# the response oscillates), against Timoshenko: 2219 Hz and 30.28 um (Euler-Bernoulli: 2251 Hz,
# 29.86 um). 600 us holds one whole first-mode period (447 us) and a third.
# Safety 0.9: small strains, the reference-configuration estimate holds.

materials:
  concrete:
    model: neo_hookean
    density: 2300
    young: 30 GPa
    poisson: 0.22

parts:
  beam:
    kind: fe
    material: concrete
    mesh:
      box: {min: [0, 0, 0], max: ["36 mm", "5 mm", "5 mm"], cells: [72, 5, 5]}
    element: hex8_full

constraints:
  - fix: all
    where: {plane: {x: 0}}

loads:
  - force: [0, 0, "3 N"]
    where: {plane: {x: "36 mm"}}
    history: step

time:
  end: 600 us
  safety: 0.9

output:
  fields: {every: 10 us, variables: [displacement, velocity, stress]}
  probes:
    - {name: tip, point: ["36 mm", "2.5 mm", "2.5 mm"], quantity: displacement, component: z}
  extrema:
    - {probe: tip, count: 1}
