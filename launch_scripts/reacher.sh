#!/usr/bin/env bash
# The reacher graph over DDS: launch_scripts/graph.sh with --setting reacher unless one is given
# (e.g. --setting reacher-authors). See graph.sh --help.
#
#   launch_scripts/reacher.sh [--setting NAME] [--envs K] [--seed N] [--domain D] [-- ROS ARGS]
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
case " $* " in
  *" --setting "*) exec "$here/graph.sh" "$@" ;;
  *) exec "$here/graph.sh" --setting reacher "$@" ;;
esac
