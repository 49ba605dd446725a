"""What the gallery's render scripts share (VTK from PyPI: pip install vtk): a frame's
spheres from its block pieces, glyphs of their radius, one wall from the walls' piece, and
an off-screen render written as a PNG."""
import glob
import vtk


def spheres(frames, step):
    """The particles of frame `step` (all block pieces in one polydata)."""
    app = vtk.vtkAppendPolyData()
    for f in sorted(glob.glob(f'{frames}/step{step:09d}_block*.vtp')):
        r = vtk.vtkXMLPolyDataReader(); r.SetFileName(f); r.Update(); app.AddInputData(r.GetOutput())
    app.Update()
    pd = app.GetOutput(); pd.GetPointData().SetActiveScalars("radius")
    return pd


def glyphs(source, color, scalar_range, lut):
    """An actor drawing each particle of the algorithm `source` (or polydata) as a sphere of
    its radius, coloured by its point array `color` through `lut` over `scalar_range`."""
    ball = vtk.vtkSphereSource(); ball.SetRadius(1.0); ball.SetThetaResolution(12); ball.SetPhiResolution(12)
    m = vtk.vtkGlyph3DMapper()
    if isinstance(source, vtk.vtkPolyData):
        m.SetInputData(source)
    else:
        m.SetInputConnection(source.GetOutputPort())
    m.SetSourceConnection(ball.GetOutputPort())
    m.SetScaleArray('radius'); m.SetScaleModeToScaleByMagnitude(); m.SetScaleFactor(1.0)
    m.SetScalarModeToUsePointFieldData(); m.SelectColorArray(color); m.SetScalarRange(*scalar_range)
    m.ScalarVisibilityOn(); m.SetLookupTable(lut)
    a = vtk.vtkActor(); a.SetMapper(m)
    return a


def wall(frames, step, index, color):
    """An actor drawing wall `index` of frame `step` from its walls' piece."""
    w = vtk.vtkXMLPolyDataReader(); w.SetFileName(f'{frames}/step{step:09d}_walls.vtp'); w.Update()
    th = vtk.vtkThreshold(); th.SetInputData(w.GetOutput()); th.SetInputArrayToProcess(0, 0, 0, 1, 'wall')
    th.SetLowerThreshold(index); th.SetUpperThreshold(index); th.Update()
    wm = vtk.vtkDataSetMapper(); wm.SetInputConnection(th.GetOutputPort()); wm.ScalarVisibilityOff()
    a = vtk.vtkActor(); a.SetMapper(wm); a.GetProperty().SetColor(*color)
    return a


def write_png(ren, out, size):
    """Renders `ren` off screen at `size` (width, height) into the PNG file `out`."""
    rw = vtk.vtkRenderWindow(); rw.SetOffScreenRendering(1); rw.AddRenderer(ren); rw.SetSize(*size); rw.Render()
    wi = vtk.vtkWindowToImageFilter(); wi.SetInput(rw); wi.Update()
    pw = vtk.vtkPNGWriter(); pw.SetFileName(out); pw.SetInputConnection(wi.GetOutputPort()); pw.Write()
    print("wrote", out)
