"""Every command the README and docs/ show runs, as written, in a fresh process, on this test run's
Blender line.

Allowed substitutions: a smaller resolution, fewer samples and frames, a smaller selection of tests
(``TESTS=``), and a temporary output folder (``out/`` becomes one). The 4.5 line uses the README's
selector: ``LINE=4.5`` on make, ``.venv-4.5/`` for ``.venv/``. There is no ``blender`` binary here: its
commands run their closest equivalent, said in each runner.
"""

import os
import re
import subprocess

import pytest

from conftest import ROOT

LINE = None


def line():
    import bpy
    return "5.0" if bpy.app.version >= (5, 0, 0) else "4.5"


def venv():
    return ROOT / (".venv" if line() == "5.0" else f".venv-{line()}")


def readme():
    return (ROOT / "README.md").read_text(encoding="utf-8")


def documents():
    """The README and every page of docs/."""
    return [readme()] + [p.read_text(encoding="utf-8") for p in sorted((ROOT / "docs").glob("*.md"))]


def sh_commands():
    blocks = [b for text in documents() for b in re.findall(r"```sh\n(.*?)```", text, flags=re.S)]
    return list(dict.fromkeys(ln.strip() for b in blocks for ln in b.splitlines() if ln.strip() and not ln.strip().startswith("#")))


def python_example():
    return re.search(r"```python\n(.*?)```", readme(), flags=re.S).group(1)


def the_two_commands():
    section = readme().split("## The two commands", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, flags=re.S).group(1)
    return [ln.strip() for ln in block.splitlines() if ln.strip()]


def on_this_line(cmd):
    """A README command is for the 4.5 line when it names it, else for 5.0."""
    mine = "LINE=4.5" in cmd or ".venv-4.5/" in cmd
    return mine == (line() == "4.5")


def run(cmd, tmp, timeout=900, env=None):
    """Run a shell command from the repository root with out/ moved to a temporary folder."""
    cmd = cmd.replace("out/", f"{tmp}/")
    full_env = dict(os.environ, **(env or {}))
    full_env.pop("BLENDER_USER_RESOURCES", None)   # the README's commands set their own
    r = subprocess.run(["bash", "-c", cmd], cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=full_env)
    assert r.returncode == 0, f"{cmd}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


SMALL = "--resolution 48 --samples 1"


def run_make_demo(cmd, tmp):
    out = tmp / "demo"
    run(f'{cmd} DEMO_ARGS="{SMALL} --out {out}"', tmp)
    assert (out / "bear.png").exists() and (out / "bear.blend").exists()


def run_make_build(cmd, tmp):
    r = run(cmd, tmp)
    assert re.search(r"pelt-[\d.]+\.zip", r.stdout), r.stdout


def run_make_install(cmd, tmp):
    run(f"{cmd} USER_DIR={tmp}/blender-user", tmp)   # into the temporary folder, not out/
    assert (tmp / "blender-user" / "extensions" / "user_default" / "pelt" / "blender_manifest.toml").exists()


def run_my_fur_script(cmd, tmp):
    # the README's example saved as my_fur_script.py, run in a fresh process where `make install` put
    # Pelt (its render written to the temporary folder, smaller)
    run(f"make install LINE={line()} USER_DIR=out/blender-user", tmp)
    code = python_example().replace("/tmp/sheep.png", str(tmp / "sheep.png"))
    code = re.sub(r"resolution_y = \d+", "resolution_y = 48", code)
    code = re.sub(r"taa_render_samples = \d+", "taa_render_samples = 2", code)
    (ROOT / "my_fur_script.py").write_text(code, encoding="utf-8")
    try:
        if cmd.startswith("blender "):
            # no blender binary here: the same script through the bpy module, the same user folder
            cmd = f"BLENDER_USER_RESOURCES=out/blender-user {venv()}/bin/python my_fur_script.py"
        run(cmd.replace(".venv/", f"{venv().name}/"), tmp)
    finally:
        (ROOT / "my_fur_script.py").unlink()
    assert (tmp / "sheep.png").exists()


def run_blender_install_file(cmd, tmp):
    # no blender binary: Blender's own `--command extension` handler (it ships in the wheel) parses the
    # README's arguments and installs; this process must then have Pelt enabled
    args = cmd.split("--command extension", 1)[1].split()
    zip_rel = next(a for a in args if a.endswith(".zip"))
    run(f"make build LINE={line()}", tmp)
    code = (
        "import sys, bpy, addon_utils\n"
        "from bl_pkg import bl_extension_cli as cli\n"
        f"code = cli.cli_extension_handler({args!r})\n"
        "assert code == 0, code\n"
        "assert 'bl_ext.user_default.pelt' in bpy.context.preferences.addons, 'not enabled'\n"
        "assert hasattr(bpy.ops.pelt, 'add_fur')\n")
    addons = next(ROOT.glob(f"{venv().name}/lib/python*/site-packages/bpy/*/scripts/addons_core"))
    run(f"BLENDER_USER_RESOURCES={tmp}/user PYTHONPATH={addons} {venv()}/bin/python -c {sh_quote(code)}", tmp)
    assert (ROOT / zip_rel).exists()


def sh_quote(s):
    return "'" + s.replace("'", "'\\''") + "'"


def run_furgen(cmd, tmp):
    run(cmd.replace(".venv/", f"{venv().name}/"), tmp)
    assert (tmp / "fur" / "shell_031.png").exists() and (tmp / "fur" / "params.json").exists()


def run_demo_script(cmd, tmp):
    if cmd.startswith("blender "):
        # no blender binary: the same script with the same `--` arguments through the bpy module
        cmd = f"{venv()}/bin/python scripts/demo.py " + cmd.split("scripts/demo.py", 1)[1]
    cmd = cmd.replace(".venv/", f"{venv().name}/")
    cmd = re.sub(r"--resolution \d+", "--resolution 40", cmd)
    cmd = re.sub(r"--frames \d+", "--frames 2", cmd)
    cmd += " --samples 1" + ("" if "--out" in cmd else f" --out {tmp}/demo")
    run(cmd, tmp)
    assert list(tmp.rglob("bear*.png"))


def run_make_test(cmd, tmp):
    # the command as written, with a smaller selection of tests (TESTS=, as DEMO_ARGS= narrows the
    # demo): it sets up every Blender line it names and runs pytest on each, and CI runs it as it is
    selection = "tests/test_metrics.py"
    r = run(f"{cmd} TESTS={selection}", tmp, timeout=1800, env={"TEST_LOGS": str(tmp / "logs")})   # not the outer run's logs
    lines = re.findall(r"== Blender (\S+) ==", r.stdout)
    expected = {"make test": ["5.0", "4.5"], "make test-5.0": ["5.0"], "make test-4.5": ["4.5"]}[cmd.replace(" LINE=4.5", "")]
    assert sorted(lines) == sorted(expected), r.stdout
    assert len(re.findall(r"\d+ passed", r.stdout)) == len(expected), r.stdout
    assert all(f"Blender {line}: passed" in r.stdout for line in expected), r.stdout
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^make test$", ci, flags=re.M), ci


def run_make_probes(cmd, tmp):
    # the command as written, narrowed to one probe of FurGen's own (a scratch copy and one numpy test)
    r = run(f'{cmd} PROBES="hair half a texel off"', tmp, timeout=900)
    assert "probes: 1 of 1 caught" in r.stdout, r.stdout


def run_benchmark(cmd, tmp):
    r = run(cmd.replace(".venv/", f"{venv().name}/"), tmp, timeout=900)
    name = re.search(r"-m benchmarks\.(\w+)", cmd).group(1)
    written = tmp / "bench" / f"{name}.md"
    assert written.exists(), r.stdout + r.stderr
    assert written.read_text().startswith("Measured by `.venv/bin/python -m benchmarks."), written.read_text()[:200]


RUNNERS = [   # (pattern, runner): every README command must match one
    (r"make (test|test-5\.0|test-4\.5)( LINE=4\.5)?$", run_make_test),
    (r"make demo( LINE=4\.5)?$", run_make_demo),
    (r"make build( LINE=4\.5)?$", run_make_build),
    (r"make install( LINE=4\.5)?$", run_make_install),
    (r"blender --command extension install-file -r user_default -e dist/pelt-[\d.]+\.zip$", run_blender_install_file),
    (r"(BLENDER_USER_RESOURCES=out/blender-user \.venv(-4\.5)?/bin/python|blender -b --python) my_fur_script\.py$", run_my_fur_script),
    (r"\.venv(-4\.5)?/bin/python -m furgen --preset bear --out out/fur$", run_furgen),
    (r"(blender -b --python scripts/demo\.py --|\.venv(-4\.5)?/bin/python scripts/demo\.py) .*$", run_demo_script),
    (r"make probes( LINE=4\.5)?$", run_make_probes),
    (r"\.venv/bin/python -m benchmarks\.furgen_speed --quick --out out/bench$", run_benchmark),
]


def runner_for(cmd):
    return next((fn for pattern, fn in RUNNERS if re.fullmatch(pattern, cmd)), None)


def test_every_readme_command_has_a_runner():
    commands = sh_commands()
    assert the_two_commands() == ["make demo", "make test"]
    missing = [c for c in commands if runner_for(c) is None]
    assert not missing, f"README commands no test runs: {missing}"


def this_lines_commands():
    """The README's commands for this run's Blender line (the other line's run covers the others)."""
    return [c for c in sh_commands() if on_this_line(c)]


@pytest.mark.render
@pytest.mark.parametrize("cmd", this_lines_commands())
def test_readme_command_runs_as_written(cmd, tmp_path):
    runner_for(cmd)(cmd, tmp_path)


def test_readme_example_script_is_short():
    # (that it works as written, in a fresh process, is test_readme_command_runs_as_written's)
    assert len(python_example().strip().splitlines()) <= 14


def test_the_docs_python_examples_run_as_shown():
    # docs' Python examples are written as interpreter sessions: each runs in a fresh process, printing
    # what it shows
    import os
    import subprocess
    import sys
    seen = 0
    for page in sorted((ROOT / "docs").glob("*.md")):
        for block in re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S):
            assert block.lstrip().startswith(">>>"), f"{page.name}: a Python example is not a session"
            script = ("import doctest, sys\n"
                      f"t = doctest.DocTestParser().get_doctest({block!r}, {{}}, {page.name!r}, None, 0)\n"
                      "r = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)\n"
                      "r.run(t)\nsys.exit(1 if r.failures or not t.examples else 0)\n")
            r = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300,
                               env=dict(os.environ, PYTHONPATH=str(ROOT)))
            assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
            seen += 1
    assert seen >= 1
