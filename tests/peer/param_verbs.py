"""rclpy side of the parameter-verb tests (tests/tests/param_verbs.rs): what each `ros2 param`
verb does, done with rclpy's own service clients, with the outcome an rclcpp node gives.

usage: param_verbs.py MODE [args]
  verbs NODE READ_ONLY_KEY [RUN_TIME_KEY=VALUE]
      dump (list, then get every name in one call), describe every name in one call,
      get_parameter_types of every name; set READ_ONLY_KEY to its own value (refused,
      'read-only', unchanged); set a double key to an integer (refused, one result);
      set RUN_TIME_KEY (a double) and read it back; a one-name get still answers.
  large NODE KEY SIZE
      set the string KEY to SIZE characters, then get it back (a reply of SIZE+ bytes)
      from a second client and compare.
  after_big_reply NODE
      ask for every name 40 times over in one get (a reply of several kB, which a peer on a
      small-MTU path may never receive); then a new client's one-name get must answer.
"""
import sys
import time

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes,
                                ListParameters, SetParameters)

from peerlib import check, main

TIMEOUT_S = 15.0


# One client per service, kept for the run (as a long-lived rclpy tool keeps its clients):
# each new client must first be matched by the server, which costs a discovery round.
_clients = {}


def call(node, srv_type, name, request, timeout=TIMEOUT_S, must_answer=True, fresh=False):
    """Calls `name`; `fresh`: on a new client of its own (destroyed after the call)."""
    import rclpy
    client = None if fresh else _clients.get(name)
    if client is None:
        client = node.create_client(srv_type, name)
        check(client.wait_for_service(timeout_sec=timeout), f"service {name} not available")
        if not fresh:
            _clients[name] = client
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if must_answer:
        check(future.done(), f"no reply from {name} within {timeout} s")
    result = future.result() if future.done() else None
    if fresh:
        node.destroy_client(client)
    return result


def list_names(node, target):
    return list(call(node, ListParameters, f"{target}/list_parameters", ListParameters.Request()).result.names)


def get(node, target, names):
    return call(node, GetParameters, f"{target}/get_parameters", GetParameters.Request(names=names)).values


def set_one(node, target, param):
    res = call(node, SetParameters, f"{target}/set_parameters", SetParameters.Request(parameters=[param])).results
    check(len(res) == 1, f"one parameter sent, {len(res)} results back: {res}")
    return res[0]



def mode_verbs(node, target, read_only_key, run_time=None):
    names = list_names(node, target)
    check(len(names) >= 2 and "use_sim_time" in names, f"list_parameters: {names}")
    # ros2 param dump: every value in one get_parameters call.
    values = get(node, target, names)
    check(len(values) == len(names), f"dump: {len(names)} names, {len(values)} values")
    unset = [n for n, v in zip(names, values) if v.type == ParameterType.PARAMETER_NOT_SET]
    check(not unset, f"dump: declared parameters without a value: {unset}")
    # ros2 param describe with every name.
    descs = call(node, DescribeParameters, f"{target}/describe_parameters",
                 DescribeParameters.Request(names=names)).descriptors
    check([d.name for d in descs] == names, f"describe: names {[d.name for d in descs]} != {names}")
    for d, v in zip(descs, values):
        check(d.type == v.type, f"describe {d.name}: type {d.type} but get says {v.type}")
    types = call(node, GetParameterTypes, f"{target}/get_parameter_types",
                 GetParameterTypes.Request(names=names)).types
    check(list(types) == [v.type for v in values], f"get_parameter_types {list(types)}")
    read_only = sorted(d.name for d in descs if d.read_only)
    check("use_sim_time" in read_only, f"use_sim_time not read-only: {read_only}")
    check(read_only_key in read_only, f"{read_only_key} not declared read-only: {read_only}")

    # ros2 param set of a read-only key: refused with the reason, value unchanged.
    before = values[names.index(read_only_key)]
    r = set_one(node, target, Parameter(name=read_only_key, value=before))
    check(not r.successful and "read-only" in r.reason, f"set read-only {read_only_key}: {r}")
    after = get(node, target, [read_only_key])[0]
    check(after == before, f"{read_only_key} changed by a refused set: {before} -> {after}")

    # ros2 param set KEY 20 on a settable double: an integer is a change of type, refused.
    # (A read-only key is refused as read-only first, as rclcpp does.)
    type_change = None
    if run_time:
        wrong_key = run_time.split("=")[0]
        r = set_one(node, target, Parameter(name=wrong_key, value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=20)))
        check(not r.successful and "not allowed" in r.reason, f"integer for double {wrong_key}: {r}")
        type_after = get(node, target, [wrong_key])[0].type
        check(type_after == ParameterType.PARAMETER_DOUBLE, f"{wrong_key} is now of type {type_after}")
        type_change = r.reason

    applied = None
    if run_time:
        key, text = run_time.split("=")
        r = set_one(node, target, Parameter(name=key, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(text))))
        check(r.successful, f"set {key}={text} refused: {r.reason}")
        applied = get(node, target, [key])[0].double_value
        check(applied == float(text), f"{key} reads {applied} after set to {text}")
    # The server answers after every reply above.
    check(len(get(node, target, ["use_sim_time"])) == 1, "one-name get after the verbs")
    return {"names": len(names), "read_only": read_only, "type_change_refused": type_change,
            "applied": applied}


def mode_large(node, target, key, size):
    text = "".join(chr(ord("a") + i % 26) for i in range(int(size)))
    r = set_one(node, target, Parameter(name=key, value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value=text)))
    check(r.successful, f"set {key} of {size} chars refused: {r.reason}")
    back = get(node, target, [key])[0].string_value
    check(back == text, f"got {len(back)} chars back, expected {len(text)}")
    check(len(get(node, target, ["use_sim_time"])) == 1, "one-name get after the large reply")
    return {"chars": len(back)}


def mode_after_big_reply(node, target):
    names = list_names(node, target)
    t0 = time.time()
    big = call(node, GetParameters, f"{target}/get_parameters",
               GetParameters.Request(names=names * 40), timeout=3.0, must_answer=False, fresh=True)
    # Whether or not that reply made it, the server must answer the next client at once.
    small = get(node, target, ["use_sim_time"])
    check(len(small) == 1 and small[0].type == ParameterType.PARAMETER_BOOL, f"after the big reply: {small}")
    return {"big_reply_arrived": big is not None, "names_asked": len(names) * 40,
            "seconds": round(time.time() - t0, 3)}


if __name__ == "__main__":
    mode, args = sys.argv[1], sys.argv[2:]
    fn = {"verbs": mode_verbs, "large": mode_large, "after_big_reply": mode_after_big_reply}[mode]
    main(lambda node: fn(node, *args))
