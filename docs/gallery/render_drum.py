"""Renders a frame of examples/rotating_drum.toml (out/rotating_drum) as a PNG with VTK
(pip install vtk): the spheres coloured by speed, the drum's wall as a wireframe.

  python3 docs/gallery/render_drum.py STEP OUT.png [OUTPUT_DIR]
"""
import sys
import vtk
from gallery import glyphs, spheres, wall, write_png

step = int(sys.argv[1]); out = sys.argv[2]
frames = (sys.argv[3] if len(sys.argv) > 3 else 'out/rotating_drum') + '/frames'
ren = vtk.vtkRenderer(); ren.SetBackground(1, 1, 1)
speed = vtk.vtkArrayCalculator(); speed.SetInputData(spheres(frames, step)); speed.AddVectorArrayName('velocity')
speed.SetFunction('mag(velocity)'); speed.SetResultArrayName('speed'); speed.Update()
lut = vtk.vtkLookupTable(); lut.SetHueRange(0.667, 0.0); lut.Build()
ren.AddActor(glyphs(speed, 'speed', (0, 0.15), lut))
bar = vtk.vtkScalarBarActor(); bar.SetLookupTable(lut); bar.SetTitle('speed (m/s)'); bar.SetNumberOfLabels(4); bar.SetWidth(0.08); bar.SetHeight(0.4); bar.SetPosition(0.88, 0.55)
for t in (bar.GetTitleTextProperty(), bar.GetLabelTextProperty()): t.SetColor(0, 0, 0)
ren.AddViewProp(bar)
drum = wall(frames, step, 0, (0.3, 0.3, 0.3)); drum.GetProperty().SetRepresentationToWireframe()
ren.AddActor(drum)
cam = ren.GetActiveCamera(); cam.SetPosition(0.05, -0.3, 0.05); cam.SetFocalPoint(0.05, 0.01, 0.05); cam.SetViewUp(0, 0, 1)
ren.ResetCamera(); cam.Zoom(1.3)
write_png(ren, out, (700, 700))
