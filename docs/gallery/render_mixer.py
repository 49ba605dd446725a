"""Renders a frame of examples/paddle_mixer.toml (out/paddle_mixer) as a PNG with VTK
(pip install vtk), seen from above and aslant: the spheres of the lower layer (ids below
1200) blue, of the upper layer orange; the paddle's blades grey.

  python3 docs/gallery/render_mixer.py STEP OUT.png [OUTPUT_DIR]
"""
import vtk, glob, sys
step = '%09d' % int(sys.argv[1]); out = sys.argv[2]
frames = (sys.argv[3] if len(sys.argv) > 3 else 'out/paddle_mixer') + '/frames'
ren = vtk.vtkRenderer(); ren.SetBackground(1, 1, 1)
app = vtk.vtkAppendPolyData()
for f in sorted(glob.glob(f'{frames}/step{step}_block*.vtp')):
    r = vtk.vtkXMLPolyDataReader(); r.SetFileName(f); r.Update(); app.AddInputData(r.GetOutput())
app.Update()
pd = app.GetOutput(); pd.GetPointData().SetActiveScalars("radius")
sphere = vtk.vtkSphereSource(); sphere.SetRadius(1.0); sphere.SetThetaResolution(12); sphere.SetPhiResolution(12)
m = vtk.vtkGlyph3DMapper(); m.SetInputData(pd); m.SetSourceConnection(sphere.GetOutputPort())
m.SetScaleArray('radius'); m.SetScaleModeToScaleByMagnitude(); m.SetScaleFactor(1.0)
m.SetScalarModeToUsePointFieldData(); m.SelectColorArray('id'); m.SetScalarRange(0, 2399); m.ScalarVisibilityOn()
lut = vtk.vtkLookupTable(); lut.SetNumberOfTableValues(2); lut.SetTableRange(0, 2399)
lut.SetTableValue(0, 0.2, 0.4, 0.8, 1.0); lut.SetTableValue(1, 0.95, 0.55, 0.1, 1.0); lut.Build()
m.SetLookupTable(lut)
a = vtk.vtkActor(); a.SetMapper(m); ren.AddActor(a)
w = vtk.vtkXMLPolyDataReader(); w.SetFileName(f'{frames}/step{step}_walls.vtp'); w.Update()
th = vtk.vtkThreshold(); th.SetInputData(w.GetOutput()); th.SetInputArrayToProcess(0,0,0,1,'wall'); th.SetLowerThreshold(0); th.SetUpperThreshold(0); th.Update()
wm = vtk.vtkDataSetMapper(); wm.SetInputConnection(th.GetOutputPort()); wm.ScalarVisibilityOff()
wa = vtk.vtkActor(); wa.SetMapper(wm); wa.GetProperty().SetColor(0.5, 0.5, 0.5); wa.GetProperty().SetOpacity(0.6)
ren.AddActor(wa)
cam = ren.GetActiveCamera(); cam.SetPosition(0.0, -0.12, 0.16); cam.SetFocalPoint(0.0, 0.0, 0.01); cam.SetViewUp(0, 0, 1)
ren.ResetCamera(); cam.Zoom(1.4)
rw = vtk.vtkRenderWindow(); rw.SetOffScreenRendering(1); rw.AddRenderer(ren); rw.SetSize(700, 600); rw.Render()
wi = vtk.vtkWindowToImageFilter(); wi.SetInput(rw); wi.Update()
pw = vtk.vtkPNGWriter(); pw.SetFileName(out); pw.SetInputConnection(wi.GetOutputPort()); pw.Write()
print("wrote", out)
