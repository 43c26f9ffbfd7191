#!/usr/bin/env python3
"""Renders gridleap's rotation scene with a VTK volume mapper and prints JSON timings.

  vtk_render.py --raw vol.raw --dims NX NY NZ --dtype uint8 --value-range LO HI \
                --mapper fixed|gpu --size 1920x1080 --frames 12 --step 0.5 [--tf TF.json] [--png first.png]

fixed: vtkFixedPointVolumeRayCastMapper (CPU threads). gpu: vtkGPUVolumeRayCastMapper on the
OpenGL that the wheel finds headless: EGL (Mesa llvmpipe here), OSMesa when libOSMesa exists.
Same camera, TF (opacity per reference step: ScalarOpacityUnitDistance = delta), sample step and
viewport as gridleap; every VTK frame is complete, so its first frame is also its converged one.
"""
import argparse
import json
import os
import resource
import statistics
import sys
import time

import numpy as np

import scene


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--raw", required=True)
    ap.add_argument("--dims", type=int, nargs=3, required=True)
    ap.add_argument("--dtype", default="uint8", choices=sorted(scene.DTYPES))
    ap.add_argument("--spacing", type=float, nargs=3, default=[1, 1, 1])
    ap.add_argument("--value-range", type=float, nargs=2, required=True)
    ap.add_argument("--mapper", choices=["fixed", "gpu"], required=True)
    ap.add_argument("--window", choices=["auto", "egl", "osmesa"], default="auto")
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--tf")
    ap.add_argument("--png", help="write frame 0 here")
    a = ap.parse_args()

    t_start = time.perf_counter()
    import vtk
    from vtk.util import numpy_support
    t_import = time.perf_counter()

    W, H = (int(x) for x in a.size.split("x"))
    nx, ny, nz = a.dims
    data = np.fromfile(a.raw, dtype=scene.DTYPES[a.dtype])
    if data.size != nx * ny * nz:
        sys.exit(f"vtk_render: {a.raw}: {data.size} voxels, expected {nx * ny * nz}")
    half, delta = scene.geometry(a.dims, a.spacing)
    img = vtk.vtkImageData()
    img.SetDimensions(nx, ny, nz)
    sp = [2 * half[i] / a.dims[i] for i in range(3)]
    img.SetSpacing(*sp)
    # Voxel centres where the model puts them: u = (i + 0.5) / n in the box [-half, half].
    img.SetOrigin(*[-half[i] + 0.5 * sp[i] for i in range(3)])
    arr = numpy_support.numpy_to_vtk(data, deep=False)
    arr.SetName("v")
    img.GetPointData().SetScalars(arr)
    t_load = time.perf_counter()

    tf = scene.load_tf(a.tf)
    lo, hi = tf.get("range", a.value_range)
    if hi == lo:
        hi = lo + 1
    ctf = vtk.vtkColorTransferFunction()
    for s, r, g, b in tf["colors"]:
        ctf.AddRGBPoint(lo + s * (hi - lo), r, g, b)
    otf = vtk.vtkPiecewiseFunction()
    for s, op in tf["opacity"]:
        otf.AddPoint(lo + s * (hi - lo), op)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    prop.SetScalarOpacityUnitDistance(delta)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()

    window = a.window
    if window == "auto" and not os.environ.get("DISPLAY"):
        window = "egl"  # skip VTK's failed X11 attempt and its warning
    if window == "egl":
        rw = vtk.vtkEGLRenderWindow()
    elif window == "osmesa":
        rw = vtk.vtkOSOpenGLRenderWindow()
    else:
        rw = vtk.vtkRenderWindow()
    rw.SetOffScreenRendering(1)
    rw.SetSize(W, H)
    ren = vtk.vtkRenderer()
    ren.SetBackground(0, 0, 0)
    rw.AddRenderer(ren)

    if a.mapper == "fixed":
        m = vtk.vtkFixedPointVolumeRayCastMapper()
        m.SetAutoAdjustSampleDistances(0)
        m.SetSampleDistance(a.step * delta)
        m.SetInteractiveSampleDistance(a.step * delta)
        m.SetImageSampleDistance(1.0)
        m.SetMinimumImageSampleDistance(1.0)
        m.SetMaximumImageSampleDistance(1.0)
    else:
        m = vtk.vtkGPUVolumeRayCastMapper()
        m.SetAutoAdjustSampleDistances(0)
        m.SetLockSampleDistanceToInputSpacing(0)
        m.SetSampleDistance(a.step * delta)
    m.SetInputData(img)
    m.SetBlendModeToComposite()
    vol = vtk.vtkVolume()
    vol.SetMapper(m)
    vol.SetProperty(prop)
    ren.AddVolume(vol)

    cams = scene.rotation_cameras(a.frames)
    cam = ren.GetActiveCamera()
    times = []
    first_png = None
    for i, c in enumerate(cams):
        cam.SetPosition(*c["eye"])
        cam.SetFocalPoint(*c["target"])
        cam.SetViewUp(*c["up"])
        cam.SetViewAngle(c["fov_y"])
        ren.ResetCameraClippingRange()
        t0 = time.perf_counter()
        rw.Render()
        if i == 0:
            # Reading the pixels back is part of delivering the first image.
            w2i = vtk.vtkWindowToImageFilter()
            w2i.SetInput(rw)
            w2i.SetInputBufferTypeToRGB()
            w2i.ReadFrontBufferOff()
            w2i.Update()
            pix = numpy_support.vtk_to_numpy(w2i.GetOutput().GetPointData().GetScalars())
            first_png = pix.reshape(H, W, 3)[::-1]  # VTK's row 0 is the bottom
        times.append((time.perf_counter() - t0) * 1000)
    if a.png is not None:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        plt.imsave(a.png, first_png)

    caps = rw.ReportCapabilities() or ""
    renderer = next((l.split(":", 1)[1].strip() for l in caps.splitlines() if "renderer" in l.lower()), "")
    out = {
        "renderer": "vtk-" + a.mapper,
        "vtk_version": vtk.vtkVersion.GetVTKVersion(),
        "window": type(rw).__name__,
        "gl_renderer": renderer,
        "size": a.size, "frames": a.frames, "step": a.step,
        "import_ms": (t_import - t_start) * 1000,
        "load_ms": (t_load - t_import) * 1000,
        "first_image_ms": times[0],
        "converged_ms": times[0],
        "median_frame_ms": statistics.median(times),
        "median_warm_frame_ms": statistics.median(times[1:]) if len(times) > 1 else times[0],
        "frame_ms": times,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
