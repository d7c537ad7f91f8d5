#!/usr/bin/env bash
# The reacher-obstacle graph over DDS: launch_scripts/graph.sh with --setting reacher-obstacle unless one is given
# (e.g. --setting reacher-obstacle-authors). See graph.sh --help.
#
#   launch_scripts/reacher-obstacle.sh [--setting NAME] [--envs K] [--seed N] [--domain D] [-- ROS ARGS]
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
case " $* " in
  *" --setting "*) exec "$here/graph.sh" "$@" ;;
  *) exec "$here/graph.sh" --setting reacher-obstacle "$@" ;;
esac
