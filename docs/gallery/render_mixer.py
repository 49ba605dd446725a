"""Renders a frame of examples/paddle_mixer.toml (out/paddle_mixer) as a PNG with VTK
(pip install vtk), seen from above and aslant: the spheres of the lower layer (ids below
1200) blue, of the upper layer orange; the paddle's blades grey.

  python3 docs/gallery/render_mixer.py STEP OUT.png [OUTPUT_DIR]
"""
import sys
import vtk
from gallery import glyphs, spheres, wall, write_png

step = int(sys.argv[1]); out = sys.argv[2]
frames = (sys.argv[3] if len(sys.argv) > 3 else 'out/paddle_mixer') + '/frames'
ren = vtk.vtkRenderer(); ren.SetBackground(1, 1, 1)
lut = vtk.vtkLookupTable(); lut.SetNumberOfTableValues(2); lut.SetTableRange(0, 2399)
lut.SetTableValue(0, 0.2, 0.4, 0.8, 1.0); lut.SetTableValue(1, 0.95, 0.55, 0.1, 1.0); lut.Build()
ren.AddActor(glyphs(spheres(frames, step), 'id', (0, 2399), lut))
paddle = wall(frames, step, 0, (0.5, 0.5, 0.5)); paddle.GetProperty().SetOpacity(0.6)
ren.AddActor(paddle)
cam = ren.GetActiveCamera(); cam.SetPosition(0.0, -0.12, 0.16); cam.SetFocalPoint(0.0, 0.0, 0.01); cam.SetViewUp(0, 0, 1)
ren.ResetCamera(); cam.Zoom(1.4)
write_png(ren, out, (700, 600))
