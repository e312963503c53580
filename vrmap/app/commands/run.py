"""`vrmap run`: one trial to a goal, building (or growing) the map."""

from __future__ import annotations

from dataclasses import dataclass

from robot.assembly import BaseOptions
from robot.world import World
from vrmap import mapfile
from vrmap.app.animation import Animation
from vrmap.app.commands.common import (
    check_point,
    drive_trial,
    options_from,
    output_dir,
    output_file,
    params_from,
    settings_from,
    summary,
    world_from,
    write_outputs,
)
from vrmap.app.track import Track
from vrmap.errors import SettingError
from vrmap.graphmap import GraphMap
from vrmap.params import RunSettings


@dataclass
class Trial:
    """What `vrmap run` drives, worked out from its arguments: the world, the base's
    options, the map (loaded or new, with the run's parameters), the run's settings, start
    and goal (map, m)."""

    world: World
    options: BaseOptions
    gmap: GraphMap
    settings: RunSettings
    start: tuple[float, float]
    goal: tuple[float, float]


def trial_from(args) -> Trial:
    """The trial `vrmap run` ARGS would drive; raises SettingError on a bad argument."""
    world = world_from(args)
    options = options_from(args, twin=True)
    gmap = mapfile.load(args.map_in) if args.map_in else None
    params = params_from(args, options.description, gmap.params if gmap else None)
    settings = settings_from(args)
    start = check_point(world, args.start or world.start, params.rho, "start")
    goal = check_point(world, args.goal or world.goal, params.rho, "goal")
    if gmap is None:
        gmap = GraphMap(params)
    gmap.params = params
    return Trial(world, options, gmap, settings, start, goal)


def main(args) -> int:
    trial = trial_from(args)
    world, options, gmap, settings = trial.world, trial.options, trial.gmap, trial.settings
    start, goal = trial.start, trial.goal
    robot = options.description
    save_to = output_file(args.save_map, "save_map") if args.save_map else None
    out = output_dir(args.out)
    animation = (Animation(world, start, goal, robot.footprint_radius, name=world.name)
                 if args.animate else None)
    try:
        track = Track()
        result = drive_trial(world, gmap, start, goal, options, settings, out,
                             animation=animation, track=track, live_at=args.live)
        write_outputs(out, world, gmap, result, settings, options, animation, track)
    finally:
        if animation is not None:
            animation.close()
    if save_to:
        try:
            mapfile.save(gmap, save_to)
        except OSError as e:  # the directory went away during the run
            raise SettingError(f"cannot write {save_to}: {e.strerror or e}",
                               setting="save_map") from None
    print(summary(result))
    if options.drawn is not None:
        print(options.drawn.summary())
    print(f"wrote {out}/result.json, map.json, run.png, run.mcap, track.csv, bus.log"
          + (", run.gif" if animation is not None else "")
          + (f"; map saved to {args.save_map}" if args.save_map else ""))
    return 0 if result.reached else 1
