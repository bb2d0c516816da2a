#!/usr/bin/python3
"""VTK's ray casters driven like gazecast, for `gazecast-bench peer`.

The bench writes a scene (JSON: the volume as a raw file, its world placement, the transfer
function table, the camera and its matrices, shading, sample distance, image size) and starts
this script with pipes. The script builds one offscreen render window per VTK mapper, prints one
JSON line (`{"ready": true, ...}` or `{"ready": false, "error": ...}`) and then answers commands,
one per line, each with one JSON line:

  render NAME        render one frame with mapper NAME (cpu | gpu): {"ms": wall time of Render()}
  save NAME PATH     write NAME's last frame as a PNG: {"saved": PATH}
  quit               exit (so does the end of stdin)

cpu is vtkFixedPointVolumeRayCastMapper (all cores), gpu is vtkOpenGLGPUVolumeRayCastMapper on
whatever OpenGL the X display gives (Mesa llvmpipe under Xvfb here). Without a DISPLAY the script
starts its own Xvfb and stops it on exit. Debian package: python3-vtk9 (scripts/packages.txt);
run it with the system interpreter (/usr/bin/python3), which is where Debian installs VTK.
"""
import argparse
import atexit
import json
import os
import signal
import subprocess
import sys
import time


def reply(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def die_with_parent():
    """In the Xvfb child: SIGTERM when this script dies, even by a crash inside VTK (atexit does
    not run then, and an orphaned Xvfb would stay)."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def start_xvfb(width, height):
    """Starts Xvfb on a free display (it picks the number and writes it to a pipe)."""
    r, w = os.pipe()
    screen = f"{max(width, 1280)}x{max(height, 1024)}x24"
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", screen, "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=die_with_parent)
    os.close(w)
    number = b""
    deadline = time.time() + 20
    while not number.endswith(b"\n") and time.time() < deadline:
        chunk = os.read(r, 16)
        if not chunk:
            break
        number += chunk
    os.close(r)
    if not number.strip():
        proc.kill()
        raise RuntimeError("Xvfb did not start (is the xvfb package installed?)")

    def stop():
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()

    atexit.register(stop)
    os.environ["DISPLAY"] = ":" + number.decode().strip()


def matrix_rows(m):
    return [[m.GetElement(i, j) for j in range(4)] for i in range(4)]


def max_diff(a, b, rows=range(4)):
    return max(abs(a[i][j] - b[i][j]) for i in rows for j in range(4))


class Peer:
    def __init__(self, vtk, scene, kind):
        self.vtk = vtk
        self.kind = kind
        w, h = scene["resolution"]
        vol = scene["volume"]
        reader = vtk.vtkImageReader()
        reader.SetFileName(vol["raw"])
        reader.SetFileDimensionality(3)
        nx, ny, nz = vol["dims"]
        reader.SetDataExtent(0, nx - 1, 0, ny - 1, 0, nz - 1)
        {"u8": reader.SetDataScalarTypeToUnsignedChar, "u16": reader.SetDataScalarTypeToUnsignedShort,
         "f32": reader.SetDataScalarTypeToFloat}[vol["format"]]()
        reader.SetDataByteOrderToLittleEndian()
        reader.SetNumberOfScalarComponents(1)
        reader.SetFileLowerLeft(True)  # keep the file's row order (voxel y = row)
        reader.SetDataSpacing(*vol["spacing_world"])
        reader.SetDataOrigin(*vol["origin_world"])
        reader.Update()

        tf = scene["transfer_function"]
        lo, hi = vol["value_min"], vol["value_max"]
        colour = vtk.vtkColorTransferFunction()
        opacity = vtk.vtkPiecewiseFunction()
        n = len(tf["table"])
        for i, (r, g, b, a) in enumerate(tf["table"]):
            v = lo + (hi - lo) * i / (n - 1)
            colour.AddRGBPoint(v, r, g, b)
            opacity.AddPoint(v, a)
        prop = vtk.vtkVolumeProperty()
        prop.SetColor(colour)
        prop.SetScalarOpacity(opacity)
        # gazecast's alpha is the opacity of one base step; VTK's is per unit distance, so the
        # unit distance is the base step.
        prop.SetScalarOpacityUnitDistance(tf["opacity_unit_distance_world"])
        prop.SetInterpolationTypeToLinear()
        shading = scene["shading"]
        if shading["enabled"]:
            prop.ShadeOn()
            prop.SetAmbient(shading["ambient"])
            prop.SetDiffuse(shading["diffuse"])
            prop.SetSpecular(shading["specular"])
            prop.SetSpecularPower(shading["shininess"])
        else:
            prop.ShadeOff()

        step = scene["sample_distance_world"]
        if kind == "cpu":
            mapper = vtk.vtkFixedPointVolumeRayCastMapper()
            mapper.SetNumberOfThreads(os.cpu_count() or 1)
            mapper.SetInteractiveSampleDistance(step)
            mapper.SetImageSampleDistance(1.0)
            mapper.SetMinimumImageSampleDistance(1.0)
            mapper.SetMaximumImageSampleDistance(1.0)
            self.threads = mapper.GetNumberOfThreads()
        else:
            mapper = vtk.vtkOpenGLGPUVolumeRayCastMapper()
            mapper.SetUseJittering(0)
            mapper.SetImageSampleDistance(1.0)
            self.threads = None
        mapper.SetSampleDistance(step)
        mapper.SetAutoAdjustSampleDistances(0)
        mapper.SetLockSampleDistanceToInputSpacing(0)
        mapper.SetBlendModeToComposite()
        mapper.SetInputConnection(reader.GetOutputPort())
        volume = vtk.vtkVolume()
        volume.SetMapper(mapper)
        volume.SetProperty(prop)

        ren = vtk.vtkRenderer()
        ren.SetBackground(*scene["background"])
        ren.AddVolume(volume)
        ren.SetTwoSidedLighting(True)  # gazecast's headlight is two-sided (|n . v|)
        # An explicit white headlight: the automatic one has a black ambient colour, and the
        # fixed-point mapper's shading tables weight the property's ambient coefficient by it
        # (vtkEncodedGradientShader: Ka * light ambient colour), so the CPU ray caster silently
        # dropped the ambient term the scene asks for; the GPU mapper applies it either way.
        light = vtk.vtkLight()
        light.SetLightTypeToHeadlight()
        light.SetAmbientColor(1.0, 1.0, 1.0)
        light.SetDiffuseColor(1.0, 1.0, 1.0)
        light.SetSpecularColor(1.0, 1.0, 1.0)
        light.SetIntensity(1.0)
        ren.AddLight(light)
        win = vtk.vtkRenderWindow()
        win.SetOffScreenRendering(1)
        win.SetMultiSamples(0)
        win.SetSize(w, h)
        win.AddRenderer(ren)

        cam = scene["camera"]
        c = ren.GetActiveCamera()
        c.SetPosition(*cam["eye"])
        c.SetFocalPoint(*cam["target"])
        c.SetViewUp(*cam["up"])
        c.SetViewAngle(cam["fov_y_deg"])  # vertical, like gazecast's
        ren.ResetCameraClippingRange()
        self.ren, self.win, self.cam, self.mapper = ren, win, c, mapper
        self.w, self.h = w, h
        win.Render()  # first frame: shader compilation, gradient tables, textures (the warm-up)
        view = matrix_rows(c.GetViewTransformMatrix())
        proj = matrix_rows(c.GetProjectionTransformMatrix(w / h, -1, 1))
        # The view matrix must be ours exactly; of the projection, the rows that place x and y
        # (the depth row follows VTK's own clipping range).
        self.view_diff = max_diff(view, cam["view_matrix"])
        self.proj_xy_diff = max_diff(proj, cam["projection_matrix"], rows=range(2))
        self.gl = ""
        if kind == "gpu":
            caps = win.ReportCapabilities() or ""
            for line in caps.splitlines():
                if "OpenGL renderer string" in line or "OpenGL version string" in line:
                    self.gl += line.split(":", 1)[-1].strip() + "; "

    def render(self):
        t0 = time.perf_counter()
        self.win.Render()
        if hasattr(self.win, "WaitForCompletion"):
            self.win.WaitForCompletion()
        return (time.perf_counter() - t0) * 1000.0

    def save(self, path):
        grab = self.vtk.vtkWindowToImageFilter()
        grab.SetInput(self.win)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        png = self.vtk.vtkPNGWriter()
        png.SetFileName(path)
        png.SetInputConnection(grab.GetOutputPort())
        png.Write()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", required=True, help="scene JSON written by gazecast-bench peer")
    ap.add_argument("--renderers", default="cpu,gpu", help="comma-separated: cpu, gpu")
    args = ap.parse_args()
    try:
        import vtkmodules.all as vtk  # noqa: F401  (python3-vtk9)
    except ImportError as e:
        reply({"ready": False, "missing": True, "error": f"VTK is not importable from {sys.executable} ({e}); "
                                        "install Debian's python3-vtk9 (scripts/setup.sh does)"})
        return 3
    try:
        with open(args.scene) as f:
            scene = json.load(f)
        if not os.environ.get("DISPLAY"):
            start_xvfb(*scene["resolution"])
        peers = {}
        for kind in [k for k in args.renderers.split(",") if k]:
            if kind not in ("cpu", "gpu"):
                raise ValueError(f"--renderers: unknown renderer '{kind}' (cpu, gpu)")
            peers[kind] = Peer(vtk, scene, kind)
    except Exception as e:  # one clear line for the bench, never a traceback on its pipe
        reply({"ready": False, "error": f"{type(e).__name__}: {e}"})
        return 3
    reply({"ready": True, "vtk_version": vtk.vtkVersion.GetVTKVersion(), "display": os.environ.get("DISPLAY"),
           "renderers": {k: {"threads": p.threads, "opengl": p.gl, "view_matrix_max_diff": p.view_diff,
                             "projection_xy_max_diff": p.proj_xy_diff} for k, p in peers.items()}})
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        try:
            if words[0] == "quit":
                break
            if words[0] == "render" and len(words) == 2 and words[1] in peers:
                reply({"ms": peers[words[1]].render()})
            elif words[0] == "save" and len(words) == 3 and words[1] in peers:
                peers[words[1]].save(words[2])
                reply({"saved": words[2]})
            else:
                reply({"error": f"bad command: {line.strip()}"})
        except Exception as e:
            reply({"error": f"{type(e).__name__}: {e}"})
    return 0


if __name__ == "__main__":
    sys.exit(main())
