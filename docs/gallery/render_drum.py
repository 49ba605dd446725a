"""Renders a frame of examples/rotating_drum.toml (out/rotating_drum) as a PNG with VTK
(pip install vtk): the spheres coloured by speed, the drum's wall as a wireframe.

  python3 docs/gallery/render_drum.py STEP OUT.png [OUTPUT_DIR]
"""
import vtk, glob, sys
step = '%09d' % int(sys.argv[1]); out = sys.argv[2]
frames = (sys.argv[3] if len(sys.argv) > 3 else 'out/rotating_drum') + '/frames'
ren = vtk.vtkRenderer(); ren.SetBackground(1, 1, 1)
app = vtk.vtkAppendPolyData()
for f in sorted(glob.glob(f'{frames}/step{step}_block*.vtp')):
    r = vtk.vtkXMLPolyDataReader(); r.SetFileName(f); r.Update(); app.AddInputData(r.GetOutput())
app.Update()
pd = app.GetOutput(); pd.GetPointData().SetActiveScalars("radius")
sphere = vtk.vtkSphereSource(); sphere.SetRadius(1.0); sphere.SetThetaResolution(12); sphere.SetPhiResolution(12)
sp = vtk.vtkArrayCalculator(); sp.SetInputData(pd); sp.AddVectorArrayName('velocity'); sp.SetFunction('mag(velocity)'); sp.SetResultArrayName('speed'); sp.Update()
m = vtk.vtkGlyph3DMapper(); m.SetInputConnection(sp.GetOutputPort()); m.SetSourceConnection(sphere.GetOutputPort())
m.SetScaleArray('radius'); m.SetScaleModeToScaleByMagnitude(); m.SetScaleFactor(1.0)
m.SetScalarModeToUsePointFieldData(); m.SelectColorArray('speed'); m.SetScalarRange(0, 0.15); m.ScalarVisibilityOn()
lut = vtk.vtkLookupTable(); lut.SetHueRange(0.667, 0.0); lut.Build(); m.SetLookupTable(lut)
bar = vtk.vtkScalarBarActor(); bar.SetLookupTable(lut); bar.SetTitle('speed (m/s)'); bar.SetNumberOfLabels(4); bar.SetWidth(0.08); bar.SetHeight(0.4); bar.SetPosition(0.88, 0.55)
for t in (bar.GetTitleTextProperty(), bar.GetLabelTextProperty()): t.SetColor(0, 0, 0)
ren.AddViewProp(bar)
a = vtk.vtkActor(); a.SetMapper(m); ren.AddActor(a)
w = vtk.vtkXMLPolyDataReader(); w.SetFileName(f'{frames}/step{step}_walls.vtp'); w.Update()
th = vtk.vtkThreshold(); th.SetInputData(w.GetOutput()); th.SetInputArrayToProcess(0,0,0,1,'wall'); th.SetLowerThreshold(0); th.SetUpperThreshold(0); th.Update()
wm = vtk.vtkDataSetMapper(); wm.SetInputConnection(th.GetOutputPort()); wm.ScalarVisibilityOff()
wa = vtk.vtkActor(); wa.SetMapper(wm); wa.GetProperty().SetRepresentationToWireframe(); wa.GetProperty().SetColor(0.3,0.3,0.3)
ren.AddActor(wa)
cam = ren.GetActiveCamera(); cam.SetPosition(0.05, -0.3, 0.05); cam.SetFocalPoint(0.05, 0.01, 0.05); cam.SetViewUp(0,0,1)
ren.ResetCamera(); cam.Zoom(1.3)
rw = vtk.vtkRenderWindow(); rw.SetOffScreenRendering(1); rw.AddRenderer(ren); rw.SetSize(700, 700); rw.Render()
wi = vtk.vtkWindowToImageFilter(); wi.SetInput(rw); wi.Update()
pw = vtk.vtkPNGWriter(); pw.SetFileName(out); pw.SetInputConnection(wi.GetOutputPort()); pw.Write()
print("wrote", out)
