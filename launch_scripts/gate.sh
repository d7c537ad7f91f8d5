#!/usr/bin/env bash
# The gate graph over DDS: launch_scripts/graph.sh with --setting gate-precision unless one is given
# (e.g. --setting gate-global). See graph.sh --help.
#
#   launch_scripts/gate.sh [--setting NAME] [--envs K] [--seed N] [--domain D] [-- ROS ARGS]
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
case " $* " in
  *" --setting "*) exec "$here/graph.sh" "$@" ;;
  *) exec "$here/graph.sh" --setting gate-precision "$@" ;;
esac
