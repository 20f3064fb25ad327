"""Deployment files checked without a Docker engine and without the ``launch`` package.

* Launch files (``src/<pkg>/launch/*.launch.py``): compile, use only the standard launch API, and -
  read by AST, and evaluated against stand-ins that take exactly the Jazzy API's keyword
  arguments - name only executables installed at ``install/<pkg>/lib/<pkg>/<exe>`` and parameter
  files in the install share dirs; every launch argument is described and every
  ``LaunchConfiguration`` is declared; the whole-graph files hold the right nodes with the right
  ``use_sim_time``; every node is namespaceable.
* Parameter files: rcl's own parser applies them to their node also under a namespace; a live
  ``vehicle_sim`` under a namespace with the clock remap publishes nothing at the root.
* ``docker/``: the files each Dockerfile copies exist (and are not docker-ignored), the lock file
  and the packages they name are the repository's, the entrypoint's executables are installed
  and its commands resolve to them, the compose file runs each node once on one DDS domain.
* ``docker/filter_lock.py``: the lock without ``ros-*`` / ``colcon-*``, keeping numpy, scipy,
  filterpy at the lock's pins.
* ``docs/integration.md``: every ``ros2 run`` / ``ros2 launch`` command names something installed;
  its GeoJSON example loads with the route planner's loader.
"""
from __future__ import annotations

import ast
import fnmatch
import os
import re
import shlex
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory

ROOT = Path(__file__).resolve().parents[1]
DOCKER = ROOT / "docker"
LOCK = ROOT / "requirements.lock"
PACKAGES = sorted(p.parent.name for p in (ROOT / "src").glob("*/package.xml"))

# DESIGN.md: node (== executable) -> package.
NODES = {
    "route_planner": "auv_route_planner",
    "path_planner": "auv_path_planner",
    "sonar_sim": "auv_obstacle_sim",
    "vehicle_sim": "auv_obstacle_sim",
    "obstacle_estimator": "auv_obstacle_sim",
    "mission_manager": "auv_mission_manager",
}
SIMULATORS = {"sonar_sim", "vehicle_sim"}
CLOCK_SOURCE = "vehicle_sim"  # runs on wall time and publishes /clock
EXPECTED_LAUNCH = {
    "auv_route_planner": {"route_planner.launch.py"},
    "auv_path_planner": {"path_planner.launch.py"},
    "auv_obstacle_sim": {"obstacle_sim.launch.py"},
    "auv_mission_manager": {"mission_manager.launch.py", "mission_sim.launch.py", "vehicle.launch.py"},
}
LAUNCH_FILES = sorted((ROOT / "src").glob("*/launch/*.launch.py"))
STANDARD_MODULES = {"os", "launch", "launch_ros", "ament_index_python", "__future__"}
NAMESPACE_ACTIONS = {"PushROSNamespace", "PushRosNamespace"}


def executable_path(pkg: str, exe: str) -> Path:
    return Path(get_package_prefix(pkg)) / "lib" / pkg / exe


def is_installed_executable(pkg: str, exe: str) -> bool:
    path = executable_path(pkg, exe)
    return path.is_file() and os.access(path, os.X_OK)


# --------------------------------------------------------------------------- launch file AST
def _call_name(node: ast.AST) -> str | None:
    if isinstance(node, ast.Call):
        f = node.func
        if isinstance(f, ast.Name):
            return f.id
        if isinstance(f, ast.Attribute):
            return f.attr
    return None


def _const_str(node: ast.AST | None) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _kw(call: ast.Call, name: str) -> ast.AST | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def _launch_config_name(node: ast.AST | None) -> str | None:
    if isinstance(node, ast.Call) and _call_name(node) == "LaunchConfiguration" and node.args:
        return _const_str(node.args[0])
    return None


class LaunchFile:
    """What a launch file declares and references, read from its AST (the file is not run)."""

    def __init__(self, path: Path):
        self.path = path
        self.package = path.parents[1].name
        self.source = path.read_text()
        self.code = compile(self.source, str(path), "exec")  # SyntaxError fails the test
        self.tree = ast.parse(self.source, str(path))
        calls = [n for n in ast.walk(self.tree) if isinstance(n, ast.Call)]
        self.node_calls = [c for c in calls if _call_name(c) == "Node"]
        self.declared = {}
        for c in calls:
            if _call_name(c) == "DeclareLaunchArgument":
                name = _const_str(c.args[0]) if c.args else _const_str(_kw(c, "name"))
                self.declared[name] = c
        self.used_configs = {_launch_config_name(c) for c in calls if _call_name(c) == "LaunchConfiguration"}
        self.namespace_pushes = [c for c in calls if _call_name(c) in NAMESPACE_ACTIONS]
        # os.path.join(get_package_share_directory("<pkg>"), "config", "<file>"), also through a
        # variable: share = get_package_share_directory("<pkg>"); os.path.join(share, ...)
        share_vars = {}
        for n in ast.walk(self.tree):
            if isinstance(n, ast.Assign) and _call_name(n.value) == "get_package_share_directory":
                for t in n.targets:
                    if isinstance(t, ast.Name) and n.value.args:
                        share_vars[t.id] = _const_str(n.value.args[0])
        self.share_files: list[tuple[str, str]] = []
        for c in calls:
            if _call_name(c) != "join" or not c.args:
                continue
            first = c.args[0]
            if _call_name(first) == "get_package_share_directory":
                pkg = _const_str(first.args[0]) if first.args else None
            elif isinstance(first, ast.Name) and first.id in share_vars:
                pkg = share_vars[first.id]
            else:
                continue
            parts = [_const_str(a) for a in c.args[1:]]
            assert pkg is not None and None not in parts, \
                f"{path.name}:{c.lineno}: share path not made of string literals; cannot verify it"
            self.share_files.append((pkg, "/".join(parts)))
        self.imports: set[str] = set()
        for n in ast.walk(self.tree):
            if isinstance(n, ast.Import):
                self.imports |= {a.name.split(".")[0] for a in n.names}
            elif isinstance(n, ast.ImportFrom) and n.module:
                self.imports.add(n.module.split(".")[0])

    def nodes(self) -> list[dict]:
        """package / executable / name / namespace kw / use_sim_time entries of each Node(...)."""
        out = []
        for c in self.node_calls:
            pkg, exe = _const_str(_kw(c, "package")), _const_str(_kw(c, "executable"))
            assert pkg and exe, f"{self.path.name}:{c.lineno}: Node package/executable must be string literals"
            use_sim_time = []
            params = _kw(c, "parameters")
            for d in ast.walk(params) if params is not None else []:
                if isinstance(d, ast.Dict):
                    for k, v in zip(d.keys, d.values):
                        if _const_str(k) == "use_sim_time":
                            use_sim_time.append(v.value if isinstance(v, ast.Constant) else "argument")
            out.append(dict(package=pkg, executable=exe, name=_const_str(_kw(c, "name")),
                            has_namespace=_kw(c, "namespace") is not None, params=params,
                            use_sim_time=use_sim_time, line=c.lineno))
        return out


@pytest.fixture(scope="module", params=LAUNCH_FILES, ids=lambda p: f"{p.parents[1].name}/{p.name}")
def launch_file(request) -> LaunchFile:
    return LaunchFile(request.param)


def test_expected_launch_files_exist():
    have = {}
    for p in LAUNCH_FILES:
        have.setdefault(p.parents[1].name, set()).add(p.name)
    for pkg, names in EXPECTED_LAUNCH.items():
        assert names <= have.get(pkg, set()), f"{pkg}: missing launch files {sorted(names - have.get(pkg, set()))}"


def test_launch_file_structure(launch_file):
    lf = launch_file
    funcs = [n.name for n in lf.tree.body if isinstance(n, ast.FunctionDef)]
    assert "generate_launch_description" in funcs, f"{lf.path.name}: no generate_launch_description()"
    assert lf.imports <= STANDARD_MODULES, f"{lf.path.name}: non-standard imports {lf.imports - STANDARD_MODULES}"
    assert lf.node_calls, f"{lf.path.name}: starts no Node"


def test_launch_arguments_described_and_declared(launch_file):
    lf = launch_file
    assert None not in lf.declared, f"{lf.path.name}: a DeclareLaunchArgument without a literal name"
    for name, call in lf.declared.items():
        desc = _const_str(_kw(call, "description"))
        assert desc and len(desc.strip()) >= 10, f"{lf.path.name}: launch argument '{name}' has no description"
    undeclared = {n for n in lf.used_configs if n not in lf.declared}
    assert not undeclared, f"{lf.path.name}: LaunchConfiguration of undeclared arguments {sorted(undeclared)}"
    assert "namespace" in lf.declared, f"{lf.path.name}: no 'namespace' argument"


def test_launch_nodes_are_installed_and_namespaceable(launch_file):
    lf = launch_file
    for n in lf.nodes():
        where = f"{lf.path.name}:{n['line']}"
        assert n["package"] in PACKAGES, f"{where}: unknown package {n['package']}"
        assert is_installed_executable(n["package"], n["executable"]), \
            f"{where}: {n['package']}/{n['executable']} not installed at {executable_path(n['package'], n['executable'])}"
        assert n["name"] == n["executable"], f"{where}: node name must equal the executable (DESIGN.md)"
        assert n["params"] is not None, f"{where}: {n['executable']} gets no parameters"
        assert n["use_sim_time"], f"{where}: {n['executable']} does not set use_sim_time explicitly"
        assert n["has_namespace"] or lf.namespace_pushes, f"{where}: {n['executable']} cannot be namespaced"
    for push in lf.namespace_pushes:
        assert push.args and _launch_config_name(push.args[0]) == "namespace", \
            f"{lf.path.name}:{push.lineno}: the pushed namespace must be the 'namespace' argument"


def test_launch_parameter_files_exist_in_install_share(launch_file):
    lf = launch_file
    assert lf.share_files, f"{lf.path.name}: names no installed parameter file"
    for pkg, rel in lf.share_files:
        path = Path(get_package_share_directory(pkg)) / rel
        assert path.is_file(), f"{lf.path.name}: {pkg} share file {rel} not installed at {path}"
    # each node's own config/<exe>.yaml is among them
    named = set(lf.share_files)
    for n in lf.nodes():
        assert (n["package"], f"config/{n['executable']}.yaml") in named, \
            f"{lf.path.name}: {n['executable']} does not get its installed config/{n['executable']}.yaml"


def test_launch_files_installed_as_built(launch_file):
    lf = launch_file
    installed = Path(get_package_share_directory(lf.package)) / "launch" / lf.path.name
    assert installed.is_file(), f"{lf.path.name} not installed at {installed} (rebuild: make build)"
    assert installed.read_text() == lf.source, f"{installed} differs from the source (rebuild: make build)"


def test_whole_graph_launch_files():
    mm = ROOT / "src" / "auv_mission_manager" / "launch"
    sim = {n["executable"]: n for n in LaunchFile(mm / "mission_sim.launch.py").nodes()}
    assert set(sim) == set(NODES), f"mission_sim.launch.py starts {sorted(sim)}, expected {sorted(NODES)}"
    for exe, n in sim.items():
        assert n["package"] == NODES[exe]
        want = exe != CLOCK_SOURCE
        assert n["use_sim_time"] == [want], f"mission_sim: {exe} use_sim_time {n['use_sim_time']}, expected {want}"
    veh_file = LaunchFile(mm / "vehicle.launch.py")
    veh = {n["executable"]: n for n in veh_file.nodes()}
    assert set(veh) == set(NODES) - SIMULATORS, f"vehicle.launch.py starts {sorted(veh)}"
    assert _const_str(_kw(veh_file.declared["use_sim_time"], "default_value")) == "false"
    for exe, n in veh.items():
        assert n["use_sim_time"] == ["argument"], f"vehicle: {exe} must take use_sim_time from the argument"


def test_every_node_has_a_package_launch_file():
    launched = {n["executable"] for p in LAUNCH_FILES if p.name not in ("mission_sim.launch.py", "vehicle.launch.py")
                for n in LaunchFile(p).nodes()}
    assert set(NODES) <= launched, f"nodes without a package launch file: {sorted(set(NODES) - launched)}"


# --------------------------------------------------------------------------- launch files, evaluated
# The keyword arguments of the Jazzy launch / launch_ros API the launch files may use. The files are
# evaluated against stand-ins that accept exactly these, so a misspelt keyword (``paramters=``) or a
# wrong class fails here although the ``launch`` package is not installed.
_EXECUTE_PROCESS_KW = ("cmd", "prefix", "name", "cwd", "env", "additional_env", "shell", "sigterm_timeout",
                       "sigkill_timeout", "emulate_tty", "output", "output_format", "cached_output", "log_cmd",
                       "on_exit", "respawn", "respawn_delay", "respawn_max_retries", "condition")
LAUNCH_API = {
    "launch": {"LaunchDescription": ("initial_entities", "deprecated_reason")},
    "launch.actions": {
        "DeclareLaunchArgument": ("name", "default_value", "description", "choices", "condition"),
        "GroupAction": ("actions", "scoped", "forwarding", "launch_configurations", "condition"),
    },
    "launch.conditions": {"IfCondition": ("predicate_expression",), "UnlessCondition": ("predicate_expression",)},
    "launch.substitutions": {"LaunchConfiguration": ("variable_name", "default")},
    "launch_ros.actions": {
        "Node": ("executable", "package", "name", "namespace", "exec_name", "parameters", "remappings",
                 "ros_arguments", "arguments") + _EXECUTE_PROCESS_KW,
        "PushROSNamespace": ("namespace", "condition"),
        "PushRosNamespace": ("namespace", "condition"),
    },
    "launch_ros.parameter_descriptions": {"ParameterValue": ("value", "value_type")},
}


class _Entity:
    """Stand-in of one launch class: records its arguments, rejects unknown keywords."""

    api: tuple[str, ...] = ()

    def __init__(self, *args, **kwargs):
        unknown = set(kwargs) - set(self.api)
        if unknown:
            raise TypeError(f"{type(self).__name__}() got unexpected keyword arguments {sorted(unknown)}")
        if len(args) > len(self.api):
            raise TypeError(f"{type(self).__name__}() takes at most {len(self.api)} positional arguments")
        self.kw = dict(zip(self.api, args))
        dup = set(self.kw) & set(kwargs)
        if dup:
            raise TypeError(f"{type(self).__name__}() got multiple values for {sorted(dup)}")
        self.kw.update(kwargs)


def _stub_modules() -> dict:
    import types

    mods = {}
    for modname, classes in LAUNCH_API.items():
        mod = types.ModuleType(modname)
        for cls, api in classes.items():
            setattr(mod, cls, type(cls, (_Entity,), {"api": api}))
        mods[modname] = mod
    mods["launch_ros"] = mods.get("launch_ros", types.ModuleType("launch_ros"))
    return mods


def evaluate_launch_file(path: Path, monkeypatch) -> list[_Entity]:
    """Run generate_launch_description() against the stand-ins; all entities, depth first."""
    for name, mod in _stub_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    namespace: dict = {"__name__": "launch_file_under_test", "__file__": str(path)}
    exec(compile(path.read_text(), str(path), "exec"), namespace)
    ld = namespace["generate_launch_description"]()
    assert type(ld).__name__ == "LaunchDescription", f"{path.name} returns {type(ld).__name__}"
    out: list[_Entity] = []

    def walk(entities):
        for e in entities:
            out.append(e)
            if type(e).__name__ == "GroupAction":
                walk(e.kw["actions"])

    walk(ld.kw["initial_entities"])
    return out


def _resolve(value, defaults: dict):
    """A LaunchConfiguration -> its argument's default; other values unchanged."""
    if type(value).__name__ == "LaunchConfiguration":
        return defaults[value.kw["variable_name"]]
    return value


def test_launch_file_evaluates_against_the_launch_api(launch_file, monkeypatch):
    entities = evaluate_launch_file(launch_file.path, monkeypatch)
    args = [e for e in entities if type(e).__name__ == "DeclareLaunchArgument"]
    defaults = {a.kw["name"]: a.kw.get("default_value") for a in args}
    for a in args:
        if a.kw.get("choices") is not None:
            assert a.kw.get("default_value") in a.kw["choices"], f"{a.kw['name']}: default not among choices"
    nodes = [e for e in entities if type(e).__name__ == "Node"]
    assert len(nodes) == len(launch_file.node_calls)
    for n in nodes:
        assert is_installed_executable(n.kw["package"], n.kw["executable"])
        files = [_resolve(p, defaults) for p in n.kw["parameters"] if not isinstance(p, dict)]
        assert files, f"{n.kw['executable']}: no parameter file"
        for f in files:
            assert isinstance(f, str) and Path(f).is_file(), f"{n.kw['executable']}: parameter file {f} not installed"
            assert Path(f).name == f"{n.kw['executable']}.yaml"
        for src, dst in n.kw.get("remappings", []):
            assert _resolve(dst, defaults).startswith("/") and src == "/clock", (src, dst)
        ros_args = [_resolve(a, defaults) for a in n.kw.get("ros_arguments", [])]
        assert all(isinstance(a, str) for a in ros_args)


# --------------------------------------------------------------------------- parameter files
@pytest.mark.parametrize("node", sorted(NODES))
def test_node_config_applies_under_a_namespace(node):
    """rcl matches a params-file key against the node's full name: ``route_planner:`` only applies
    to /route_planner, so under ``namespace:=auv1`` the node would silently run on its defaults.
    ``/**:`` or ``/**/<node>:`` apply in every namespace. Checked with rcl's own parser."""
    import rclpy
    from rclpy.context import Context

    from auv_mission_manager.bringup import DomainClaim

    pkg = NODES[node]
    cfg = Path(get_package_share_directory(pkg)) / "config" / f"{node}.yaml"
    assert cfg.is_file(), f"{pkg}: config/{node}.yaml not installed at {cfg}"
    data = yaml.safe_load(cfg.read_text())
    expected = set()
    for key, body in (data or {}).items():
        expected |= set((body or {}).get("ros__parameters", {}))
    expected.discard("use_sim_time")
    assert expected, f"{cfg}: no ros__parameters"
    ns = f"/ns_{uuid.uuid4().hex[:6]}"
    with DomainClaim(60, 101) as claim:
        ctx = Context()
        rclpy.init(args=["--ros-args", "--params-file", str(cfg), "-r", f"__ns:={ns}"],
                   context=ctx, domain_id=claim.id)
        try:
            probe = rclpy.create_node(node, context=ctx, automatically_declare_parameters_from_overrides=True)
            applied = set(probe.get_parameters_by_prefix(""))
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    missing = expected - applied
    assert not missing, (f"{cfg}: under namespace {ns} the parameters {sorted(missing)[:5]}... do not reach "
                         f"{ns}/{node}; key the file '/**:' or '/**/{node}:' (keys: {sorted(data)})")


#: the installed YAML's use_sim_time: the vehicle's nodes run on the system clock when started
#: with their own file (`ros2 run ... --params-file`, docker/entrypoint.sh); the simulation sets
#: true itself (mission_sim, the launch files, compose). sonar_sim only exists in simulation.
YAML_SIM_TIME = {"route_planner": False, "path_planner": False, "obstacle_estimator": False,
                 "mission_manager": False, "vehicle_sim": False, "sonar_sim": True}


@pytest.mark.parametrize("node", sorted(NODES))
def test_node_config_clock(node):
    """A vehicle node started with its installed YAML and no /clock publisher must not wait on
    /clock: under use_sim_time true the manager aborts every goal after clock_timeout."""
    cfg = Path(get_package_share_directory(NODES[node])) / "config" / f"{node}.yaml"
    params = {}
    for body in (yaml.safe_load(cfg.read_text()) or {}).values():
        params.update((body or {}).get("ros__parameters", {}))
    assert params.get("use_sim_time") is YAML_SIM_TIME[node], \
        f"{cfg}: use_sim_time {params.get('use_sim_time')!r}, expected {YAML_SIM_TIME[node]} set explicitly"


# --------------------------------------------------------------------------- docker/
def dockerfile_instructions(path: Path) -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) with line continuations joined and comments dropped."""
    out, buf = [], ""
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not buf and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            buf += line[:-1] + " "
            continue
        buf += line
        instr, _, args = buf.strip().partition(" ")
        out.append((instr.upper(), args.strip()))
        buf = ""
    return out


def copy_sources(args: str) -> list[str]:
    """Build-context sources of a COPY/ADD (none for COPY --from=<stage>)."""
    if args.startswith("["):
        import json
        parts = json.loads(args)
    else:
        parts = shlex.split(args)
    flags = [p for p in parts if p.startswith("--")]
    if any(f.startswith("--from") for f in flags):
        return []
    parts = [p for p in parts if not p.startswith("--")]
    assert len(parts) >= 2, f"COPY needs a source and a destination: {args}"
    return parts[:-1]


def dockerignore_patterns() -> list[str]:
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    return [ln.strip().rstrip("/") for ln in lines if ln.strip() and not ln.startswith("#")]


def is_ignored(rel: str, patterns: list[str]) -> bool:
    rel = rel.rstrip("/")
    parts = rel.split("/")
    for pat in patterns:
        for i in range(1, len(parts) + 1):
            prefix = "/".join(parts[:i])
            if fnmatch.fnmatch(prefix, pat) or (pat.startswith("**/") and fnmatch.fnmatch(parts[i - 1], pat[3:])):
                return True
    return False


DOCKERFILES = {"Dockerfile": "ros:jazzy-ros-base", "Dockerfile.wheels": "python:3.11-slim-bookworm"}


@pytest.mark.parametrize("name", sorted(DOCKERFILES))
def test_dockerfile_copies_existing_files(name):
    instrs = dockerfile_instructions(DOCKER / name)
    assert [a for i, a in instrs if i == "FROM"] == [DOCKERFILES[name]]
    patterns = dockerignore_patterns()
    copied = []
    for instr, args in instrs:
        if instr in ("COPY", "ADD"):
            for src in copy_sources(args):
                assert not re.match(r"^[a-z]+://", src), f"{name}: {instr} from a URL: {src}"
                path = ROOT / src
                assert path.exists(), f"{name}: {instr} source {src} does not exist in the repository"
                assert not is_ignored(src, patterns), f"{name}: {instr} source {src} is excluded by .dockerignore"
                copied.append(src.rstrip("/"))
    assert "requirements.lock" in copied, f"{name} does not copy the repository's requirements.lock"
    assert "src" in copied, f"{name} does not copy src/"
    assert "docker/entrypoint.sh" in copied
    entry = [a for i, a in instrs if i == "ENTRYPOINT"]
    assert entry == ['["/usr/local/bin/auv-entrypoint"]']


def test_vehicle_dockerfile_uses_the_filtered_lock_and_colcon():
    text = " ".join(a for _, a in dockerfile_instructions(DOCKER / "Dockerfile"))
    assert "docker/filter_lock.py requirements.lock --apt-numeric -o /tmp/requirements.vehicle.txt" in text
    # apt's numeric stack, not the lock's: apt's message types are built against apt's numpy
    assert re.search(r"apt-get install .*python3-numpy python3-scipy python3-matplotlib python3-yaml", text)
    assert "pip install --no-cache-dir -r /tmp/requirements.vehicle.txt" in text
    assert re.search(r"colcon\)\"? build --base-paths /opt/auv/src", text), "colcon build of src/ missing"
    assert "source /opt/ros/jazzy/setup.bash" in text


def test_wheel_dockerfile_runs_the_same_build_as_make_build():
    instrs = dockerfile_instructions(DOCKER / "Dockerfile.wheels")
    runs = " ".join(a for i, a in instrs if i == "RUN")
    assert "make build" in runs
    # make build is scripts/build.sh, which installs exactly requirements.lock
    assert re.search(r"^build:.*\n\t@?bash scripts/build\.sh", (ROOT / "Makefile").read_text(), re.M)
    assert 'LOCK="$ROOT/requirements.lock"' in (ROOT / "scripts" / "build.sh").read_text()
    for tool in ("cmake", "g++", "make", "git"):
        assert re.search(rf"apt-get install[^&]*\b{re.escape(tool)}(\s|$)", runs), f"{tool} not installed"


def test_docker_files_name_only_repository_packages():
    named = set()
    for name in ("Dockerfile", "Dockerfile.wheels", "compose.yaml", "entrypoint.sh"):
        named |= set(re.findall(r"\bauv_[a-z_]+\b", (DOCKER / name).read_text()))
    unknown = named - set(PACKAGES)
    assert not unknown, f"docker/ names packages that are not in src/: {sorted(unknown)}"
    assert set(NODES.values()) <= named


def test_package_python_dependencies_are_in_the_vehicle_requirements():
    """Every python3-* exec_depend of src/ packages is pip-installed from the filtered lock."""
    kept = _filtered_dists()
    for xml in (ROOT / "src").glob("*/package.xml"):
        for key in re.findall(r"<(?:exec_)?depend>(python3-[\w-]+)</", xml.read_text()):
            dep, dist = key.removeprefix("python3-"), _pypi_dist(key)
            assert dist in kept, f"{xml.parent.name} needs python3-{dep}; '{dist}' is not in the filtered lock"


#: rosdep keys of the Python distributions the packages import (the rest are ROS packages of
#: the same name as their Python module)
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "matplotlib": "python3-matplotlib",
               "yaml": "python3-yaml", "filterpy": "python3-filterpy", "pytest": "python3-pytest",
               "hypothesis": "python3-hypothesis"}


def _filtered_dists(*args: str) -> set[str]:
    """The (normalised) distributions docker/filter_lock.py keeps of the lock, with ``args``."""
    res = run_filter(*args)
    assert res.returncode == 0, res.stderr
    return {re.sub(r"[-_.]+", "-", ln.split("==")[0]).lower() for ln in res.stdout.splitlines()
            if ln and not ln.startswith("#")}


def _pypi_dist(key: str) -> str:
    """The PyPI distribution (normalised) of a python3-* rosdep key of ROSDEP_KEYS."""
    return {"python3-yaml": "pyyaml"}.get(key, key.removeprefix("python3-"))


def _imported_keys(files, own: set[str]) -> dict[str, str]:
    """rosdep key -> one file importing it, over ``files`` (absolute imports only; the standard
    library and ``own`` modules left out)."""
    found: dict[str, str] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            for top in (m.split(".")[0] for m in mods):
                if top not in sys.stdlib_module_names and top not in own:
                    found.setdefault(ROSDEP_KEYS.get(top, top), f.name)
    return found


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_what_the_package_imports(pkg):
    """A rosdep / colcon install on a vehicle installs what package.xml names: every module the
    package's code and launch files import is a <depend>/<exec_depend>, every one its tests
    import also may be a <test_depend> (a deployer's import scan found eleven missing)."""
    src = ROOT / "src" / pkg
    xml = (src / "package.xml").read_text()
    run = set(re.findall(r"<(?:depend|exec_depend)>([^<]+)</", xml))
    test = set(re.findall(r"<test_depend>([^<]+)</", xml))
    tests = sorted((src / "test").rglob("*.py")) if (src / "test").is_dir() else []
    code = [f for f in sorted(src.rglob("*.py")) if f not in tests and f.name != "setup.py"]
    own = {pkg} | {f.stem for f in tests}
    missing = {k: f for k, f in _imported_keys(code, own).items() if k not in run}
    assert not missing, f"{pkg}/package.xml lacks <exec_depend> for {missing} (key: a file importing it)"
    missing = {k: f for k, f in _imported_keys(tests, own).items() if k not in run | test}
    assert not missing, f"{pkg}/package.xml lacks <test_depend> for {missing}"


def test_interfaces_with_an_action_depend_on_action_msgs():
    xml = (ROOT / "src" / "auv_interfaces" / "package.xml").read_text()
    assert list((ROOT / "src" / "auv_interfaces" / "action").glob("*.action"))
    assert "<depend>action_msgs</depend>" in xml


def test_vehicle_image_installs_every_python_dependency():
    """The vehicle image's recipe (apt's python3-* packages + the lock filtered with
    --apt-numeric) covers every python3-* dependency of the package.xml files."""
    text = " ".join(a for _, a in dockerfile_instructions(DOCKER / "Dockerfile"))
    apt = set(re.findall(r"\b(python3-[\w-]+)", text.split("apt-get install", 1)[1].split("&&", 1)[0]))
    pip = _filtered_dists("--apt-numeric")
    for xml in (ROOT / "src").glob("*/package.xml"):
        for dep in re.findall(r"<(?:exec_)?depend>(python3-[\w-]+)</", xml.read_text()):
            dist = _pypi_dist(dep)
            assert dep in apt or dist in pip, f"{xml.parent.name} needs {dep}: neither apt-installed nor pip-installed"


# --------------------------------------------------------------------------- lock filter
def run_filter(*args: str, lock: Path = LOCK) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(DOCKER / "filter_lock.py"), str(lock), *args],
                          capture_output=True, text=True)


def test_filter_lock_drops_ros_and_colcon_and_keeps_the_pins():
    res = run_filter()
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stdout.splitlines() if ln and not ln.startswith("#")]
    names = {ln.split("==")[0].lower(): ln for ln in lines}
    assert not [n for n in names if n.startswith(("ros-", "ros_", "colcon-", "colcon_"))], names
    lock_lines = {ln.strip() for ln in LOCK.read_text().splitlines() if ln.strip() and not ln.startswith("#")}
    assert set(lines) <= lock_lines, f"lines not verbatim from the lock: {set(lines) - lock_lines}"
    for keep in ("numpy", "scipy", "filterpy", "matplotlib", "pyyaml"):
        assert keep in names, f"{keep} dropped"
        assert names[keep] in lock_lines
    # what is dropped is exactly the ROS wheels, colcon and the named apt build tools
    dropped = {ln.split("==")[0].lower() for ln in lock_lines} - set(names)
    assert any(d.startswith("ros-") for d in dropped) and any(d.startswith("colcon-") for d in dropped)
    others = {d for d in dropped if not d.startswith(("ros-", "colcon-"))}
    assert others <= {"catkin-pkg", "empy", "lark-parser", "setuptools", "distlib", "notify2", "argcomplete",
                      "docutils"}, others


def test_filter_lock_options_and_errors(tmp_path):
    res = run_filter("--exclude", "NumPy")
    assert res.returncode == 0 and not re.search(r"^numpy==", res.stdout, re.M | re.I)
    out = tmp_path / "req.txt"
    assert run_filter("-o", str(out)).returncode == 0 and "scipy==" in out.read_text()
    res = run_filter("--apt-numeric")
    names = {ln.split("==")[0].lower() for ln in res.stdout.splitlines() if ln and not ln.startswith("#")}
    assert res.returncode == 0 and "filterpy" in names and "hypothesis" in names
    assert not names & {"numpy", "scipy", "matplotlib", "contourpy", "kiwisolver", "pillow", "pyyaml"}, names
    bad = tmp_path / "bad.lock"
    bad.write_text("numpy>=2\n")
    res = run_filter(lock=bad)
    assert res.returncode == 1 and "not an exact pin" in res.stderr


# --------------------------------------------------------------------------- entrypoint
ENTRYPOINT = DOCKER / "entrypoint.sh"


def entrypoint_table() -> dict[str, str]:
    body = re.search(r"declare -A PACKAGE_OF=\((.*?)\n\)", ENTRYPOINT.read_text(), re.S)
    assert body, "no PACKAGE_OF table in docker/entrypoint.sh"
    return dict(re.findall(r"\[([\w-]+)\]=(\w+)", body.group(1)))


def test_entrypoint_syntax_and_executables_installed():
    assert os.access(ENTRYPOINT, os.X_OK), "docker/entrypoint.sh is not executable"
    subprocess.run(["bash", "-n", str(ENTRYPOINT)], check=True)
    table = entrypoint_table()
    for exe, pkg in NODES.items():
        assert table.get(exe) == pkg, f"entrypoint maps {exe} to {table.get(exe)}, expected {pkg}"
    missing = [f"{pkg}/{exe}" for exe, pkg in sorted(table.items()) if not is_installed_executable(pkg, exe)]
    assert not missing, f"the entrypoint names executables that are not installed: {missing}"
    nodes_line = re.search(r'^NODES="([^"]*)"', ENTRYPOINT.read_text(), re.M)
    assert nodes_line and set(nodes_line.group(1).split()) == set(NODES)


def _entrypoint(*args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("AUV_DRY_RUN",)}
    env.update(AUV_ROOT=str(ROOT), AUV_DRY_RUN="1")
    return subprocess.run(["bash", str(ENTRYPOINT), *args], capture_output=True, text=True, env=env, timeout=60)


@pytest.mark.parametrize("node", sorted(NODES))
def test_entrypoint_runs_each_node_with_its_installed_config(node):
    pkg = NODES[node]
    res = _entrypoint(node, "--ros-args", "-p", "use_sim_time:=true")
    assert res.returncode == 0, res.stderr
    argv = shlex.split(res.stdout)
    if Path(f"/opt/ros/{os.environ.get('ROS_DISTRO', 'jazzy')}/setup.bash").is_file():
        assert argv[:4] == ["ros2", "run", pkg, node]
    else:  # the wheel environment (this machine, the wheels image): the installed file itself
        assert Path(argv[0]) == executable_path(pkg, node) and is_installed_executable(pkg, node)
    i = argv.index("--params-file")
    assert Path(argv[i + 1]) == Path(get_package_share_directory(pkg)) / "config" / f"{node}.yaml"
    assert Path(argv[i + 1]).is_file()
    assert argv[i + 2] == "--" and argv[-3:] == ["--ros-args", "-p", "use_sim_time:=true"]


def test_entrypoint_other_commands():
    assert _entrypoint("help").returncode == 0
    res = _entrypoint("mission_sim", "--help")
    assert res.returncode == 0 and "mission_sim" in res.stdout
    assert "--params-file" not in res.stdout  # only the six nodes get a config
    res = _entrypoint("python3", "-V")
    assert res.returncode == 0 and shlex.split(res.stdout) == ["python3", "-V"]
    res = _entrypoint("launch", "vehicle")
    if Path("/opt/ros/jazzy/setup.bash").is_file():
        assert shlex.split(res.stdout) == ["ros2", "launch", "auv_mission_manager", "vehicle.launch.py"]
    else:
        assert res.returncode == 2 and "mission_sim" in res.stderr


# --------------------------------------------------------------------------- compose
def test_compose_runs_each_node_once_on_one_domain():
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    services = compose["services"]
    table = entrypoint_table()
    started = {}
    for name, svc in services.items():
        build = svc.get("build")
        if build:
            context = (DOCKER / build["context"]).resolve()
            assert context == ROOT, f"{name}: build context {context} is not the repository root"
            assert (context / build["dockerfile"]).is_file()
        env = svc.get("environment", {})
        assert "ROS_DOMAIN_ID" in env and env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST", name
        assert svc.get("network_mode") == "host" and svc.get("ipc") == "host" and svc.get("pid") == "host", name
        if "profiles" in svc:
            continue
        cmd = svc["command"]
        assert cmd[0] in table, f"{name}: {cmd[0]} is not an entrypoint executable"
        started[cmd[0]] = cmd
    assert set(started) == set(NODES), f"compose starts {sorted(started)}, expected {sorted(NODES)}"
    for exe, cmd in started.items():
        want = "false" if exe == CLOCK_SOURCE else "true"
        assert f"use_sim_time:={want}" in cmd, f"compose: {exe} must run with use_sim_time {want}"


def test_dockerignore_excludes_build_products():
    patterns = dockerignore_patterns()
    for must in (".venv", "ros2_ws/build", "ros2_ws/install", "ros2_ws/log", "reports"):
        assert is_ignored(must, patterns), f".dockerignore does not exclude {must}"
    for kept in ("src/auv_interfaces/package.xml", "requirements.lock", "scripts/build.sh", "ros2_ws/env.sh"):
        assert not is_ignored(kept, patterns), f".dockerignore excludes {kept}"


# --------------------------------------------------------------------------- docs
def test_integration_doc_commands_name_installed_things():
    doc = (ROOT / "docs" / "integration.md").read_text()
    runs = re.findall(r"ros2 run (auv_\w+) ([\w-]+)", doc)
    launches = re.findall(r"ros2 launch (auv_\w+) ([\w.-]+\.launch\.py)", doc)
    assert runs and launches
    for pkg, exe in runs:
        assert is_installed_executable(pkg, exe), f"docs/integration.md: ros2 run {pkg} {exe}: not installed"
    for pkg, lf in launches:
        path = Path(get_package_share_directory(pkg)) / "launch" / lf
        assert path.is_file(), f"docs/integration.md: ros2 launch {pkg} {lf}: not installed"
    for lf in set(re.findall(r"(\w+\.launch\.py)", doc)):
        assert any(p.name == lf for p in LAUNCH_FILES), f"docs/integration.md names unknown {lf}"


def test_integration_doc_graph_example_loads(tmp_path):
    """The GeoJSON example of docs/integration.md loads with the route planner's own loader as the
    text says: z optional (0), tasks from edge metadata, directed edges."""
    from auv_route_planner.core.graph import load_geojson

    doc = (ROOT / "docs" / "integration.md").read_text()
    blocks = re.findall(r"```json\n(.*?)```", doc, re.S)
    assert len(blocks) == 1, "expected one json example in docs/integration.md"
    f = tmp_path / "graph.geojson"
    f.write_text(blocks[0])
    g = load_geojson(f)
    assert g.n_nodes == 2 and g.n_edges == 2
    assert list(g.positions[g.node_index(2)]) == [1200.0, 300.0, 0.0]
    k = g.edge_index(1001)
    assert g.priority[k] == 5.0 and g.duration[k] == 120.0 and g.has_task[k]
    assert not g.has_task[g.edge_index(1002)]
    assert (g.edge_src[k], g.edge_dst[k]) == (g.node_index(1), g.node_index(2))
    nav2 = Path(get_package_share_directory("auv_route_planner")) / "config" / "example_nav2_graph.geojson"
    assert load_geojson(nav2).n_edges > 0, "the Nav2-layout example with Nav2's own metadata must load"


# --------------------------------------------------------------------------- namespacing, live
@pytest.mark.system
def test_namespace_and_clock_remap_move_the_simulator(probe, ros_domain, log_dir):
    """Two simulated vehicles on one domain: each vehicle_sim under its namespace, with its own
    clock topic (the arguments mission_sim.launch.py passes), publishes nothing at the root."""
    from rclpy.executors import SingleThreadedExecutor

    from auv_mission_manager.bringup import Bringup, NodeSpec

    ns = f"/auv_{uuid.uuid4().hex[:6]}"
    cfg = Path(get_package_share_directory("auv_obstacle_sim")) / "config" / "vehicle_sim.yaml"
    spec = NodeSpec("auv_obstacle_sim", "vehicle_sim", params_file=cfg, namespace=ns,
                    remaps={"/clock": f"{ns}/clock"})
    want = {f"{ns}/clock", f"{ns}/odom"}
    executor = SingleThreadedExecutor(context=probe.context)
    executor.add_node(probe)
    try:
        with Bringup([spec], domain_id=ros_domain, log_dir=log_dir) as b:
            deadline = time.monotonic() + 20.0
            own: set[str] = set()
            while time.monotonic() < deadline and not want <= own:
                b.check_alive()
                executor.spin_once(timeout_sec=0.1)
                if ("vehicle_sim", ns) in probe.get_node_names_and_namespaces():
                    own = {t for t, _ in probe.get_publisher_names_and_types_by_node("vehicle_sim", ns)}
            assert want <= own, f"vehicle_sim in {ns} publishes {sorted(own)}, expected {sorted(want)}"
            assert not probe.get_publishers_info_by_topic("/clock"), "vehicle_sim still publishes /clock"
            assert not probe.get_publishers_info_by_topic("/odom")
    finally:
        executor.remove_node(probe)
        executor.shutdown()


@pytest.mark.system
def test_every_odom_subscription_takes_a_best_effort_driver(probe, ros_domain, log_dir):
    """The nodes that read ``odom`` (mission_manager, path_planner, sonar_sim; their installed
    parameter files) subscribe best effort: a navigation driver that publishes it with
    SensorDataQoS matches them (a reliable subscription never did: the stack never saw the
    vehicle), and so does the simulator's reliable publisher."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import ReliabilityPolicy

    from auv_mission_manager.bringup import Bringup, NodeSpec

    nodes = [("auv_mission_manager", "mission_manager"), ("auv_path_planner", "path_planner"),
             ("auv_obstacle_sim", "sonar_sim")]
    specs = [NodeSpec(pkg, exe, params_file=Path(get_package_share_directory(pkg)) / "config" / f"{exe}.yaml")
             for pkg, exe in nodes]
    executor = SingleThreadedExecutor(context=probe.context)
    executor.add_node(probe)
    try:
        with Bringup(specs, domain_id=ros_domain, log_dir=log_dir) as b:
            deadline = time.monotonic() + 30.0
            want = {exe for _, exe in nodes}
            subs: dict = {}
            # until every subscriber is known by name (its node name comes after its endpoint)
            while time.monotonic() < deadline and set(subs) != want:
                b.check_alive()
                executor.spin_once(timeout_sec=0.1)
                subs = {i.node_name: i.qos_profile.reliability for i in probe.get_subscriptions_info_by_topic("/odom")}
            assert set(subs) == want, f"odom subscribers: {sorted(subs)}"
            assert all(r == ReliabilityPolicy.BEST_EFFORT for r in subs.values()), subs
    finally:
        executor.remove_node(probe)
        executor.shutdown()
