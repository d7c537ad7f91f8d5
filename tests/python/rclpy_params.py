"""An rclpy parameter client, as `ros2 param` uses it, against the graph's nodes.

`ros2param` (list, get, describe, set, dump) is built on rclpy's `AsyncParameterClient`, whose
calls are the rcl_interfaces services list_parameters, get_parameters, describe_parameters,
get_parameter_types and set_parameters. This script makes those calls for tests/ros2_parameters.rs
and prints one JSON line on stdout; it exits non-zero, saying why on stderr, if a node's services
do not appear or a call goes unanswered within the timeout.

    rclpy_params.py query NODE...        list, then get, describe and get_types of every name
    rclpy_params.py set NODE NAME=VALUE  set_parameters with one parameter per argument (a
                                         double, integer or string, as YAML would read it)

`query` prints {"NODE": {"names": [...], "values": {name: value}, "types": {name: type},
"described": {name: type}, "sizes": {"list": bytes, "get": ..., "describe": ..., "types": ...}}}
where sizes are the responses' CDR sizes as rclpy serialises them. `set` prints
[{"name": ..., "successful": bool, "reason": str}, ...] in argument order.
"""

import json
import math
import os
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import serialize_message

SERVICE_TIMEOUT = 60.0
# SPRL_CALL_TIMEOUT: a test that expects a call to go unanswered need not wait the default.
CALL_TIMEOUT = float(os.environ.get('SPRL_CALL_TIMEOUT', '30'))


def json_safe(value):
    """The report with every non-finite float as its text ('inf', '-inf', 'nan'): JSON has no
    Infinity, and a parameter may hold one (a threshold table's first step, "no bound")."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def fail(message):
    print(message, file=sys.stderr, flush=True)
    sys.exit(1)


def wait_for_services(node, client, name):
    deadline = time.monotonic() + SERVICE_TIMEOUT
    while not client.services_are_ready():
        if time.monotonic() > deadline:
            fail(f'{name}: the parameter services did not appear within {SERVICE_TIMEOUT} s')
        rclpy.spin_once(node, timeout_sec=0.1)


def call(node, name, what, future):
    rclpy.spin_until_future_complete(node, future, timeout_sec=CALL_TIMEOUT)
    if not future.done():
        fail(f'{name}: {what} was not answered within {CALL_TIMEOUT} s')
    response = future.result()
    if response is None:
        fail(f'{name}: {what} failed: {future.exception()}')
    return response, len(serialize_message(response))


def query(node, name):
    client = AsyncParameterClient(node, name)
    wait_for_services(node, client, name)
    listed, list_size = call(node, name, 'list_parameters', client.list_parameters())
    names = list(listed.result.names)
    if not names:
        fail(f'{name}: list_parameters returned no names')
    got, get_size = call(node, name, 'get_parameters', client.get_parameters(names))
    described, describe_size = call(
        node, name, 'describe_parameters', client.describe_parameters(names))
    typed, types_size = call(
        node, name, 'get_parameter_types', client.get_parameter_types(names))
    if len(got.values) != len(names):
        fail(f'{name}: get_parameters gave {len(got.values)} values for {len(names)} names')
    if len(described.descriptors) != len(names):
        fail(f'{name}: describe_parameters gave {len(described.descriptors)} descriptors '
             f'for {len(names)} names')
    if len(typed.types) != len(names):
        fail(f'{name}: get_parameter_types gave {len(typed.types)} types for {len(names)} names')
    values, types, desc = {}, {}, {}
    for n, v, d, t in zip(names, got.values, described.descriptors, typed.types):
        if v.type == ParameterType.PARAMETER_NOT_SET:
            fail(f'{name}: get_parameters says listed parameter {n} is not set')
        if d.name != n:
            fail(f'{name}: describe_parameters answered {d.name} for {n}')
        values[n] = parameter_value_to_python(v)
        types[n] = t
        desc[n] = d.type
    return {
        'names': names,
        'values': values,
        'types': {n: int(t) for n, t in types.items()},
        'value_types': {n: int(v.type) for n, v in zip(names, got.values)},
        'described': {n: int(t) for n, t in desc.items()},
        'sizes': {'list': list_size, 'get': get_size, 'describe': describe_size,
                  'types': types_size},
    }


def parse_value(text):
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return text


def set_parameters(node, name, assignments):
    client = AsyncParameterClient(node, name)
    wait_for_services(node, client, name)
    parameters = []
    for a in assignments:
        key, sep, text = a.partition('=')
        if not sep:
            fail(f'set: {a!r} is not NAME=VALUE')
        parameters.append(Parameter(key, value=parse_value(text)))
    response, _ = call(node, name, 'set_parameters', client.set_parameters(parameters))
    if len(response.results) != len(parameters):
        fail(f'{name}: set_parameters gave {len(response.results)} results '
             f'for {len(parameters)} parameters')
    return [{'name': p.name, 'successful': bool(r.successful), 'reason': r.reason}
            for p, r in zip(parameters, response.results)]


def main():
    if len(sys.argv) < 3 or sys.argv[1] not in ('query', 'set'):
        fail(__doc__)
    rclpy.init()
    node = rclpy.create_node('sprl_param_probe')
    try:
        if sys.argv[1] == 'query':
            report = {n: query(node, n) for n in sys.argv[2:]}
        else:
            report = set_parameters(node, sys.argv[2], sys.argv[3:])
        print(json.dumps(json_safe(report), allow_nan=False), flush=True)
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == '__main__':
    main()
