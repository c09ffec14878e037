"""Every class of config mistake gives one clear ConfigError naming file and field.

Bad files are written from the text of configs/acc.toml with one mutation each,
so each test checks exactly one mistake against an otherwise valid file.
"""
import re
from pathlib import Path

import pytest

from resmpc.offline.config import ConfigError, load_config
from resmpc.runtime import cli

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
TEMPLATE = (CONFIGS / "acc.toml").read_text()
BJ_TEMPLATE = (CONFIGS / "bujarbaruah2021.toml").read_text()


def _section_span(text: str, section: str) -> tuple[int, int]:
    if section == "":
        start = 0
    else:
        m = re.search(rf"^\[{re.escape(section)}\]\s*$", text, flags=re.M)
        assert m, f"no section [{section}] in template"
        start = m.end()
    nxt = re.search(r"^\[[^\]]+\]\s*$", text[start:], flags=re.M)
    return start, start + nxt.start() if nxt else len(text)


def _key_span(text: str, section: str, key: str) -> tuple[int, int]:
    """Span of the whole `key = value  # comment` statement (multi-line arrays included)."""
    s0, s1 = _section_span(text, section)
    m = re.search(rf"^{re.escape(key)}\s*=", text[s0:s1], flags=re.M)
    assert m, f"no key {section}.{key} in template"
    i = s0 + m.end()
    depth, in_str = 0, False
    while i < len(text):
        ch = text[i]
        if ch == '"':
            in_str = not in_str
        elif not in_str and ch in "[{":
            depth += 1
        elif not in_str and ch in "]}":
            depth -= 1
        elif not in_str and ch == "#" and depth == 0:
            break
        elif ch == "\n" and depth == 0:
            break
        i += 1
    j = text.find("\n", i)
    return s0 + m.start(), len(text) if j < 0 else j


def set_key(text: str, section: str, key: str, value: str) -> str:
    a, b = _key_span(text, section, key)
    return text[:a] + f"{key} = {value}" + text[b:]


def del_key(text: str, section: str, key: str) -> str:
    a, b = _key_span(text, section, key)
    return text[:a] + text[b:]


def add_key(text: str, section: str, key: str, value: str) -> str:
    _, s1 = _section_span(text, section)
    if section == "":
        return f"{key} = {value}\n" + text
    return text[:s1] + f"{key} = {value}\n" + text[s1:]


def _det(text: str, **kv: str) -> str:
    """[detector] with kind/lag replaced by the given entries (whatever the template has)."""
    for key in ("kind", "lag"):
        if re.search(rf"^{key}\s*=", text[slice(*_section_span(text, "detector"))], flags=re.M):
            text = del_key(text, "detector", key)
    for key, value in kv.items():
        text = add_key(text, "detector", key, value)
    return text


def del_section(text: str, section: str) -> str:
    m = re.search(rf"^\[{re.escape(section)}\]\s*$", text, flags=re.M)
    _, s1 = _section_span(text, section)
    return text[:m.start()] + text[s1:]


def test_template_mutations_are_exact():
    assert load_config(CONFIGS / "acc.toml").n == 3
    t = set_key(TEMPLATE, "model", "A", "[[1.0]]")
    assert "-2.1739130434782608" not in t and "[[1.0]]" in t and "B = [[0.0], [0.0]" in t
    assert "tau = 0.2" in del_key(TEMPLATE, "detector", "window")     # other sections untouched


CASES = {
    # wrong shapes
    "A_not_square": (lambda t: set_key(t, "model", "A", "[[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]"), "model.A"),
    "A_ragged": (lambda t: set_key(t, "model", "A", "[[0.0, 1.0, 2.0], [3.0], [1.0, 2.0, 3.0]]"), "model.A"),
    "B_rows_not_n": (lambda t: set_key(t, "model", "B", "[[0.0], [1.0]]"), "model.B"),
    "B_vector_not_matrix": (lambda t: set_key(t, "model", "B", "[0.0, 0.0, 1.0]"), "model.B"),
    "x_min_length": (lambda t: set_key(t, "constraints", "x_min", "[-100.0, -100.0]"), "constraints.x_min"),
    "u_max_length": (lambda t: set_key(t, "constraints", "u_max", "[20.0, 20.0]"), "constraints.u_max"),
    "Q_wrong_size": (lambda t: set_key(t, "cost", "Q", "[10.0, 10.0]"), "cost.Q"),
    # weights
    "R_not_pd": (lambda t: set_key(t, "cost", "R", "[0.0]"), "cost.R"),
    "R_negative": (lambda t: set_key(t, "cost", "R", "[-2.0]"), "cost.R"),
    "Q_not_psd": (lambda t: set_key(t, "cost", "Q", "[10.0, -1.0, 10.0]"), "cost.Q"),
    "Q_not_symmetric": (lambda t: set_key(t, "cost", "Q", "[[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]"),
                        "cost.Q"),
    "Rf_not_pd": (lambda t: set_key(t, "detector", "Rf", "[0.01, 0.0, 0.01]"), "detector.Rf"),
    # boxes
    "x_box_empty": (lambda t: set_key(t, "constraints", "x_max", "[10.0, -100.0, 100.0]"), "constraints.x_max"),
    "u_box_inverted": (lambda t: set_key(t, "constraints", "u_max", "[-30.0]"), "constraints.u_max"),
    "origin_outside_x": (lambda t: set_key(t, "constraints", "x_min", "[1.0, -100.0, -100.0]"),
                         "constraints.x_min"),
    "origin_outside_u": (lambda t: set_key(t, "constraints", "u_min", "[5.0]"), "constraints.u_min"),
    "origin_on_boundary": (lambda t: set_key(t, "constraints", "x_max", "[0.0, 100.0, 100.0]"),
                           "constraints.x_min"),
    # signs / ranges
    "chi_negative": (lambda t: set_key(t, "uncertainty", "chi_bar", "[0.01, -0.01, 0.01]"), "uncertainty.chi_bar"),
    "chi_ge_one": (lambda t: set_key(t, "uncertainty", "chi_bar", "[0.01, 1.0, 0.01]"), "uncertainty.chi_bar"),
    "eps_negative": (lambda t: set_key(t, "uncertainty", "eps_bar", "[0.1, 0.1, -0.1]"), "uncertainty.eps_bar"),
    "d_ext_negative": (lambda t: set_key(t, "uncertainty", "d_ext", "[-0.01, 0.01, 0.01]"), "uncertainty.d_ext"),
    "tau_zero": (lambda t: set_key(t, "model", "tau", "0.0"), "model.tau"),
    "N_zero": (lambda t: set_key(t, "cost", "N", "0"), "cost.N"),
    "omega_max_gt_1": (lambda t: set_key(t, "grid", "omega_max", "1.5"), "grid.omega_max"),
    # unknown keys / choices
    "unknown_top_level": (lambda t: add_key(t, "", "colour", '"blue"'), "colour"),
    "unknown_section": (lambda t: t + "\n[solver]\nname = \"osqp\"\n", "solver"),
    "unknown_in_section": (lambda t: add_key(t, "model", "taus", "0.2"), "model.taus"),
    "unknown_in_optional_section": (lambda t: add_key(t, "terminal", "maxiter", "10"), "terminal.maxiter"),
    "bad_choice": (lambda t: set_key(t, "model", "discretization", '"rk4"'), "model.discretization"),
    "bad_attack_model": (lambda t: set_key(t, "uncertainty", "attack_model", '"worst"'), "uncertainty.attack_model"),
    # missing
    "missing_section": (lambda t: del_section(t, "cost"), "cost"),
    "missing_constraints": (lambda t: del_section(t, "constraints"), "constraints"),
    "missing_field": (lambda t: del_key(t, "model", "tau"), "model.tau"),
    "missing_u_max": (lambda t: del_key(t, "constraints", "u_max"), "constraints.u_max"),
    "missing_chi": (lambda t: del_key(t, "uncertainty", "chi_bar"), "uncertainty.chi_bar"),
    # types
    "tau_string": (lambda t: set_key(t, "model", "tau", '"0.2"'), "model.tau"),
    "x_min_text_entry": (lambda t: set_key(t, "constraints", "x_min", '["abc", -100.0, -100.0]'),
                         "constraints.x_min"),
    "Q_text": (lambda t: set_key(t, "cost", "Q", '"diag"'), "cost.Q"),
    "N_float": (lambda t: set_key(t, "cost", "N", "5.5"), "cost.N"),
    "substeps_bool": (lambda t: set_key(t, "model", "substeps", "true"), "model.substeps"),
    "shared_not_bool": (lambda t: set_key(t, "gain", "shared", "1"), "gain.shared"),
    "A_nan": (lambda t: set_key(t, "model", "A", "[[nan, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]"), "model.A"),
    "section_not_table": (lambda t: add_key(del_section(t, "grid"), "", "grid", "3"), "grid"),
    # detector kind and lag (kind "lag", NOT IN THE PAPER)
    "detector_bad_kind": (lambda t: _det(t, kind='"cusum"'), "detector.kind"),
    "detector_lag_zero": (lambda t: _det(t, kind='"lag"', lag="0"), "detector.lag"),
    "detector_lag_float": (lambda t: _det(t, kind='"lag"', lag="1.5"), "detector.lag"),
    "detector_lag_above_substeps": (lambda t: _det(t, kind='"lag"', lag="21"), "detector.lag"),
    "detector_lag_without_kind_lag": (lambda t: _det(t, kind='"chi2"', lag="2"), "detector.lag"),
    "detector_lag_without_threshold": (lambda t: _det(del_key(t, "detector", "threshold"), kind='"lag"', lag="1"),
                                       "detector.threshold"),
}


def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _check_error(e: ConfigError, path: Path, field: str):
    msg = str(e)
    assert e.source == str(path)
    assert msg.startswith(str(path) + ":"), msg
    assert f"'{field}'" in msg or f"'.{field}'" in msg, msg
    assert "expected" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("case", sorted(CASES))
def test_config_error_names_file_and_field(case, tmp_path):
    mutate, field = CASES[case]
    text = mutate(TEMPLATE)
    assert text != TEMPLATE
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, field)
    assert ei.value.field.lstrip(".") == field


def test_unknown_top_level_key_field_has_no_leading_dot(tmp_path):
    path = _write(tmp_path, add_key(TEMPLATE, "", "colour", '"blue"'))
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    assert ei.value.field == "colour"


@pytest.mark.parametrize("section,key,value", [
    ("uncertainty", "eps_bar", '["0.1", 0.1, 0.1]'),
    ("uncertainty", "eps_bar", "[true, 0.1, 0.1]"),
    ("cost", "R", '["2.0"]'),
])
def test_quoted_or_boolean_array_entries_rejected(section, key, value, tmp_path):
    path = _write(tmp_path, set_key(TEMPLATE, section, key, value))
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, f"{section}.{key}")


def test_gain_poles_outside_unit_circle(tmp_path):
    text = set_key(TEMPLATE, "gain", "design", '"place"')
    text = add_key(text, "gain", "poles", "[0.5, 1.2, 0.3]")
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "gain.poles")
    # and a missing required K for design = "given"
    path = _write(tmp_path, set_key(TEMPLATE, "gain", "design", '"given"'), "given.toml")
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "gain.K")


def test_polytopic_shapes(tmp_path):
    assert load_config(CONFIGS / "bujarbaruah2021.toml").uncertainty.form == "polytopic"
    bad = set_key(BJ_TEMPLATE, "uncertainty", "dB_vertices", "[[[0.0, 0.1]], [[0.1, 0.0]]]")
    path = _write(tmp_path, bad)
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "uncertainty.dB_vertices")
    path = _write(tmp_path, del_key(BJ_TEMPLATE, "uncertainty", "w_max"), "nowmax.toml")
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "uncertainty.w_max")
    path = _write(tmp_path, add_key(BJ_TEMPLATE, "uncertainty", "chi_bar", "[0.01, 0.01]"), "mixed.toml")
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "uncertainty.chi_bar")


def test_toml_syntax_error(tmp_path):
    path = _write(tmp_path, TEMPLATE.replace("[cost]", "[cost", 1))
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "<syntax>")
    assert "TOML" in str(ei.value)


def test_missing_file(tmp_path):
    path = tmp_path / "does_not_exist.toml"
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    _check_error(ei.value, path, "<file>")


CLI_CASES = ["R_not_pd", "unknown_in_section", "missing_section", "x_box_empty", "tau_string"]


@pytest.mark.parametrize("case", CLI_CASES + ["<syntax>", "<file>"])
def test_cli_prints_one_error_line_and_exits_2(case, tmp_path, capsys):
    if case == "<syntax>":
        path = _write(tmp_path, TEMPLATE + "\nthis is not toml\n")
        field = "<syntax>"
    elif case == "<file>":
        path, field = tmp_path / "missing.toml", "<file>"
    else:
        mutate, field = CASES[case]
        path = _write(tmp_path, mutate(TEMPLATE))
    out_dir = tmp_path / "out"
    rc = cli.main(["offline", "--config", str(path), "--out", str(out_dir), "--quiet"])
    cap = capsys.readouterr()
    assert rc == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("resmpc: error: " + str(path)), lines[0]
    assert f"'{field}'" in lines[0]
    assert "Traceback" not in cap.err + cap.out
    assert cap.out == ""
    assert not (out_dir / "sets.json").exists()
