"""The panofloor flow (seed 002): from co-registered panoramas to a floorplan (part 1, Sec. 4)
and on to an explorable tour (part 2, Secs. 5-6).

    homes -> scene (scene_source) -> depth (pano_depth) -> density (density_map) -> denoise (denoiser)
          -> segment (segmenter) -> openings (labels, depth) -> clutter -> floorplan
          (world-scaled) -> evaluate, export;  scene -> labels (pano_semantics)
    floorplan -> graph (doors) -> paths (path_planner), paths_baseline (path_baseline)
    scene, depth -> stereo (view_synth, MCOP); paths -> videos (video_synth, upsampler)
    -> export_tour (exporter); synth_eval (view_synth, renderer, psnr, ssim) -> evaluate_tour

Every per-home step is a map over the batch of homes, cached element by element, so changing the
denoiser recomputes neither depth nor density maps. A home whose input is bad fails alone (the
flow is built with item failures, engine.dag.Flow): it is listed as unavailable in the metrics
with its one-line reason, and the rest of the batch finishes.
"""

from __future__ import annotations

from engine.cache import settings as cache_settings
from engine.dag import Flow
from engine.errors import ConfigError
from engine.settings import as_settings
from flows.panofloor.artifacts import HomeSpec
from flows.panofloor.clutter import clutter_home
from flows.panofloor.density import build_density, denoise_home, record_densities, record_maps
from flows.panofloor.depth import predict_depth
from flows.panofloor.evaluation import depth_scores, evaluate
from flows.panofloor.export import export
from flows.panofloor.floorplan import record_floorplans, segment_home, world_floorplan
from flows.panofloor.graph import graph_home
from flows.panofloor.inputs import list_homes, load_home, media_limit
from flows.panofloor.openings import label_home, place_openings, record_labels
from flows.panofloor.paths import plan_home
from flows.panofloor.settings import TourSettings
from flows.panofloor.stereo import stereo_home
from flows.panofloor.tour import export_tour
from flows.panofloor.tour_eval import evaluate_tour, synth_scores
from flows.panofloor.videos import videos_home


def homes_params(homes, source=None, fingerprint: str = "stat") -> dict:
    """The `homes` step's settings plus what they name: the suite document, and with `source`
    (the scene_source config) the parts the source holds when no home is listed (the floors of
    a multi-floor tour, the tours of a dataset folder: SceneSource.parts) and the fingerprint of
    the files each home's own overrides point the source at. Every later key derives from this
    step's key (list elements are keyed by position), so an edited suite file or an edited file
    of one home's folder must change it; the whole batch then recomputes."""
    from omegaconf import OmegaConf

    params = OmegaConf.to_container(homes, resolve=True) if OmegaConf.is_config(homes) else dict(homes)
    if params.get("suite"):
        from flows.scenes import load_suite

        params["suite_doc"] = load_suite(params["suite"])
    if source is not None and not any(params.get(k) for k in ("suite", "seeds", "overrides")):
        from engine.registry import instantiate

        parts = instantiate(source, slot="scene_source").parts()
        if parts:
            params["parts"] = [[name, dict(overrides)] for name, overrides in parts]
    if source is not None:
        from engine.registry import files_fingerprint

        homes_files = {}
        for home in list_homes(params):
            if home.overrides:
                node = OmegaConf.merge(source, OmegaConf.create(home.overrides))
                homes_files[home.name] = files_fingerprint(node, fingerprint)
        if any(homes_files.values()):
            params["home_files"] = homes_files
    return params


def build(cfg) -> Flow:
    p = cfg.panofloor
    if p.density.get("source", "predicted") not in ("predicted", "exact"):
        raise ConfigError(f"panofloor.density.source={p.density.source!r}: use predicted or exact")
    flow = Flow("panofloor", cfg, item_failures=True)
    batch = homes_params(p.homes, cfg.get("scene_source"), cache_settings(cfg.get("cache", "on"))[1])
    homes = flow.step("homes", list_homes, params=batch)
    scenes = flow.map("scene", load_home, over=homes, item="home",
                      plugins={"source": "scene_source"}, params=p.input)
    depth = flow.map("depth", predict_depth, over=scenes, item="scene",
                     plugins={"estimator": "pano_depth"})
    density = flow.map("density", build_density, over=depth, item="home", params=p.density,
                       plugins={"mapper": "density_map"}, record=record_densities)
    denoised = flow.map("denoise", denoise_home, over=density, item="home",
                        plugins={"denoiser": "denoiser"}, record=record_maps)
    segmented = flow.map("segment", segment_home, over=denoised, item="home",
                         inputs={"depths": depth}, plugins={"segmenter": "segmenter"})
    labels = flow.map("labels", label_home, over=scenes, item="scene", inputs={"depths": depth},
                      plugins={"labeller": "pano_semantics"}, record=record_labels)
    segmented = flow.map("openings", place_openings, over=segmented, item="home",
                         inputs={"labels": labels, "depths": depth}, plugins={"placer": "openings"})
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
    tour = p.get("tour")
    if tour is not None and as_settings(tour, TourSettings).enabled:
        add_tour(flow, tour, scenes, depth, floorplans, list_homes(batch))
    return flow


def add_tour(flow: Flow, t, scenes, depth, floorplans, homes: list[HomeSpec]) -> None:
    """Part 2: door graph, paths, MCOP stereo, transition videos, tour export, evaluation (`t`:
    the `panofloor.tour` section; each step gets its own part, its `max_homes` counting the
    captures of `homes`, the batch: inputs.media_limit)."""
    from omegaconf import OmegaConf

    def media(section):
        params = OmegaConf.to_container(section, resolve=True)
        return {**params, "max_homes": media_limit(homes, params.get("max_homes"))}

    settings = as_settings(t, TourSettings)
    graph = flow.map("graph", graph_home, over=floorplans, item="home", inputs={"depths": depth},
                     plugins={"builder": "graph_builder"}, params={"floorplan": settings.floorplan})
    planning = {"reverse": settings.reverse}
    paths = flow.map("paths", plan_home, over=graph, item="home", inputs={"depths": depth},
                     plugins={"planner": "path_planner"}, params=planning)
    baseline = flow.map("paths_baseline", plan_home, over=graph, item="home", inputs={"depths": depth},
                        plugins={"planner": "path_baseline"}, params=planning)
    stereo = flow.map("stereo", stereo_home, over=scenes, item="scene", inputs={"depths": depth},
                      plugins={"synth": "view_synth"}, params=media(t.stereo))
    videos = flow.map("videos", videos_home, over=paths, item="home",
                      inputs={"scenes": scenes, "depths": depth},
                      plugins={"synth": "video_synth", "upsampler": "upsampler"}, params=media(t.video))
    flow.step("export_tour", export_tour, inputs={"paths": paths, "stereo": stereo, "videos": videos},
              plugins={"exporter": "exporter"}, cache=False)
    synth = flow.map("synth_eval", synth_scores, over=scenes, item="scene", inputs={"depths": depth},
                     plugins={"synth": "view_synth", "renderer": "renderer", "psnr": "metrics.psnr",
                              "ssim": "metrics.ssim"}, params=media(t.eval))
    flow.step("evaluate_tour", evaluate_tour,
              inputs={"synth": synth, "paths": paths, "baseline": baseline}, metrics=True)
