"""The panofloor flow, part 1 (seed 002, Sec. 4): from co-registered panoramas to a floorplan.

    homes -> scene (scene_source) -> depth (pano_depth) -> density -> denoise (denoiser)
          -> segment (segmenter) -> clutter -> floorplan (world-scaled) -> evaluate, export

Every per-home step is a map over the batch of homes, cached element by element, so changing the
denoiser recomputes neither depth nor density maps. A home whose input is bad carries its one-line
error downstream and is listed as unavailable in the metrics; the rest of the batch finishes.
"""

from __future__ import annotations

from engine.dag import Flow
from flows.panofloor.clutter import clutter_home
from flows.panofloor.density import build_density, denoise_home, record_densities, record_maps
from flows.panofloor.depth import predict_depth
from flows.panofloor.evaluation import depth_scores, evaluate
from flows.panofloor.export import export
from flows.panofloor.floorplan import record_floorplans, segment_home, world_floorplan
from flows.panofloor.inputs import list_homes, load_home


def build(cfg) -> Flow:
    p = cfg.panofloor
    flow = Flow("panofloor", cfg)
    homes = flow.step("homes", list_homes, params=p.homes)
    scenes = flow.map("scene", load_home, over=homes, item="home",
                      plugins={"source": "scene_source"}, params=p.input)
    depth = flow.map("depth", predict_depth, over=scenes, item="scene",
                     plugins={"estimator": "pano_depth"})
    density = flow.map("density", build_density, over=depth, item="home", params=p.density,
                       record=record_densities)
    denoised = flow.map("denoise", denoise_home, over=density, item="home",
                        plugins={"denoiser": "denoiser"}, record=record_maps)
    segmented = flow.map("segment", segment_home, over=denoised, item="home",
                         plugins={"segmenter": "segmenter"})
    clutter = flow.map("clutter", clutter_home, over=density, item="home",
                       inputs={"floorplans": segmented}, params=p.clutter)
    floorplans = flow.map("floorplan", world_floorplan, over=segmented, item="home",
                          inputs={"clutter": clutter, "densities": density},
                          record=record_floorplans)
    depth_metrics = flow.map("depth_metrics", depth_scores, over=depth, item="home",
                             plugins={"metric": "metrics.depth"})
    flow.step("evaluate", evaluate, inputs={"floorplans": floorplans, "depths": depth_metrics},
              plugins={"floorplan_metric": "metrics.floorplan"}, metrics=True)
    flow.step("export", export, inputs={"floorplans": floorplans, "densities": density,
                                        "denoised": denoised, "clutter": clutter}, cache=False)
    return flow
