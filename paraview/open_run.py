"""Open a breakdem run in ParaView: spheres scaled by their radius, coloured by a chosen array.

In the ParaView GUI: View > Python Shell > Run Script, or start ParaView with

    paraview --script=paraview/open_run.py        (asks nothing: set RUN_DIR below or BREAKDEM_RUN)

From a terminal (pvpython, no window needed):

    pvpython paraview/open_run.py RUN_DIR [--color ARRAY] [--screenshot out.png] [--check]

``--color`` picks a particle array (default ``velocity_m_s``, by magnitude;
others: radius_m, fracture_energy_J_kg, damage, generation, family,
material, id ...).  ``--screenshot`` renders the last time step to a PNG.
``--check`` prints, as JSON, every time step of the particle series with
its particle count and array names, then the time steps and cell counts of
the surface series, read through ParaView's own readers (the output tests
use it).

Particles are drawn with the Glyph filter: a sphere of radius 0.5 scaled by
the array ``diameter_m`` gives each particle its true radius.  The ``walls``
and ``striker`` series, when present, are drawn as surfaces.
"""

import argparse
import json
import os
import sys

from paraview import simple as pv

RUN_DIR = os.environ.get("BREAKDEM_RUN", "")


def open_run(run_dir, color="velocity_m_s", render=True):
    """Load the run's .pvd series into the active view; return (particles reader, glyph)."""
    particles = pv.PVDReader(registrationName="particles", FileName=os.path.join(run_dir, "particles.pvd"))
    glyph = pv.Glyph(registrationName="spheres", Input=particles, GlyphType="Sphere")
    glyph.GlyphType.Radius = 0.5                  # unit diameter, scaled by diameter_m
    glyph.GlyphType.ThetaResolution = 16
    glyph.GlyphType.PhiResolution = 16
    glyph.ScaleArray = ["POINTS", "diameter_m"]
    glyph.ScaleFactor = 1.0
    glyph.OrientationArray = ["POINTS", "No orientation array"]
    glyph.GlyphMode = "All Points"
    if not render:
        return particles, glyph
    view = pv.GetActiveViewOrCreate("RenderView")
    display = pv.Show(glyph, view)
    pv.ColorBy(display, ("POINTS", color, "Magnitude"))
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)
    for series in ("walls", "striker"):
        path = os.path.join(run_dir, f"{series}.pvd")
        if os.path.isfile(path):
            surface = pv.PVDReader(registrationName=series, FileName=path)
            shown = pv.Show(surface, view)
            shown.Opacity = 0.35 if series == "walls" else 0.8
    view.ResetCamera()
    scene = pv.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    return particles, glyph


def check(run_dir):
    """Every time step of the particle series: time, particle count, arrays (for tests)."""
    particles, glyph = open_run(run_dir, render=False)
    particles.UpdatePipelineInformation()
    times = list(particles.TimestepValues) if particles.TimestepValues else [0.0]
    steps = []
    for time in times:
        particles.UpdatePipeline(time)
        info = particles.GetDataInformation()
        arrays = sorted(particles.PointData.keys())
        glyph.UpdatePipeline(time)
        bounds = glyph.GetDataInformation().GetBounds()
        steps.append({"time": time, "points": info.GetNumberOfPoints(), "arrays": arrays,
                      "glyph_bounds": list(bounds),
                      "diameter_range": list(particles.PointData["diameter_m"].GetRange())
                      if info.GetNumberOfPoints() else None})
    return steps


def check_surfaces(run_dir):
    """For each surface series present: its time steps and cell count at each (for tests)."""
    out = {}
    for series in ("walls", "striker"):
        path = os.path.join(run_dir, f"{series}.pvd")
        if not os.path.isfile(path):
            continue
        reader = pv.PVDReader(registrationName=series + "_check", FileName=path)
        reader.UpdatePipelineInformation()
        times = list(reader.TimestepValues) if reader.TimestepValues else [0.0]
        cells = []
        for time in times:
            reader.UpdatePipeline(time)
            cells.append(reader.GetDataInformation().GetNumberOfCells())
        out[series] = {"times": times, "cells": cells}
    return out


def main(argv):
    parser = argparse.ArgumentParser(description="open a breakdem run in ParaView")
    parser.add_argument("run_dir", nargs="?", default=RUN_DIR)
    parser.add_argument("--color", default="velocity_m_s")
    parser.add_argument("--screenshot")
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    if not args.run_dir:
        parser.error("give the run folder (or set BREAKDEM_RUN)")
    if args.check:
        print(json.dumps(check(args.run_dir)))
        print(json.dumps(check_surfaces(args.run_dir)))
        return 0
    open_run(args.run_dir, color=args.color)
    if args.screenshot:
        scene = pv.GetAnimationScene()
        scene.AnimationTime = scene.EndTime
        pv.SaveScreenshot(args.screenshot, pv.GetActiveView(), ImageResolution=[1024, 768])
    return 0


if __name__ == "__main__":
    # ParaView's GUI runs scripts with no argv of their own
    sys.exit(main(sys.argv[1:] if len(sys.argv) > 1 or RUN_DIR == "" else [RUN_DIR]))
