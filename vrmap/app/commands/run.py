"""`vrmap run`: one trial to a goal, building (or growing) the map."""

from __future__ import annotations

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


def main(args) -> int:
    world = world_from(args)
    options = options_from(args, twin=True)
    robot = options.description
    gmap = mapfile.load(args.map_in) if args.map_in else None
    params = params_from(args, robot, gmap.params if gmap else None)
    settings = settings_from(args)
    start = check_point(world, args.start or world.start, params.rho, "start")
    goal = check_point(world, args.goal or world.goal, params.rho, "goal")
    save_to = output_file(args.save_map, "save_map") if args.save_map else None
    out = output_dir(args.out)
    if gmap is None:
        gmap = GraphMap(params)
    gmap.params = params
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
