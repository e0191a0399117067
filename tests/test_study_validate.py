"""`babblelab study validate`: every problem at once, each with its field and the file's line."""

import json
from pathlib import Path

import pytest
from PIL import Image

from babblelab.cli import main
from babblelab.study import StudyError, parse_study
from babblelab.study.lines import key_lines, line_of
from babblelab.study.validate import check_file, check_text

STUDIES = Path(__file__).resolve().parents[1] / "studies"

OBJECTS = ('[[objects]]\nid = "cookie"\nlabel = "Cookie"\nkey = "1"\nsatisfies = "hunger"\n\n'
           '[[objects]]\nid = "drink"\nlabel = "Drink"\nkey = "2"\nsatisfies = "thirst"\n\n'
           '[[objects]]\nid = "teddy"\nlabel = "Teddy bear"\nkey = "3"\nsatisfies = "curiosity"\n')


# The line scanner ----------------------------------------------------------------------------

def test_lines_follow_tables_arrays_of_tables_and_inline_tables():
    text = ('slug = "x"\n'                       # 1
            "[policy]\n"                         # 2
            'name = "greedy"  # a comment\n'     # 3
            "\n"                                 # 4
            "[[conditions]]\n"                   # 5
            'name = "a"\n'                       # 6
            "[[conditions]]\n"                   # 7
            'name = "b"\n'                       # 8
            'policy = { name = "softmax", temperature = 0.5 }\n'  # 9
            "[motivation]\n"                     # 10
            "decay.hunger = 0.1\n")              # 11
    lines = key_lines(text)
    assert lines[("slug",)] == 1
    assert lines[("policy", "name")] == 3
    assert lines[("conditions", 0, "name")] == 6
    assert lines[("conditions", 1)] == 7
    assert lines[("conditions", 1, "policy", "temperature")] == 9
    assert lines[("motivation", "decay", "hunger")] == 11


def test_lines_skip_the_inside_of_strings_and_number_array_items():
    text = ('title = """A title\n'         # 1
            "[not_a_table]\n"               # 2
            'x = 1"""\n'                    # 3
            "needs = [\n"                   # 4
            '  "hunger",  # first\n'        # 5
            "  'thirst',\n"                 # 6
            "]\n"                           # 7
            "[\"quoted key\".inner]\n"      # 8
            "a = 'it''s'\n")                # 9 (two literal strings are not valid TOML; the scan must not care)
    lines = key_lines(text)
    assert ("not_a_table",) not in lines and ("x",) not in lines
    assert (lines[("needs", 0)], lines[("needs", 1)]) == (5, 6)
    assert lines[("quoted key", "inner")] == 8


def test_a_missing_key_points_at_its_table():
    lines = key_lines('[end]\nrule = "converged"\n')
    assert line_of(lines, ("end", "window")) == 1
    assert line_of(lines, ("policy", "name")) is None


def test_lines_of_the_shipped_studies_match_the_text():
    for path in STUDIES.glob("*.toml"):
        text = path.read_text()
        for key_path, line in key_lines(text).items():
            if isinstance(key_path[-1], str) and len(key_path) > 1 and not isinstance(key_path[-2], int):
                written = text.split("\n")[line - 1]
                assert key_path[-1] in written, (path.name, key_path, line, written)


# Every problem at once ----------------------------------------------------------------------

BAD = ('needs = ["hunger", "thirst"]\n'             # 1
       "[questionnaires]\n"                         # 2
       'likert = "no"\n'                            # 3
       "[[objects]]\n"                              # 4
       'id = "cookie"\nlabel = "Cookie"\nkey = "1"\nsatisfies = "hunger"\n'  # 5-8
       "[[objects]]\n"                              # 9
       'id = "ball"\nlabel = "Ball"\nkey = "2"\nsatisfies = "play"\n'        # 10-13
       "[feedback.dot]\n"                           # 14
       'hunger = "happy_arms"\nthirst = "happy_arms"\n'                      # 15-16
       "[motivation]\n"                             # 17
       "decay = { hunger = 0.01, thirst = 0.012 }\n"                         # 18
       "[end]\n"                                    # 19
       "window = 0\n")                              # 20


def test_every_problem_is_reported_with_field_and_line():
    report = check_text(BAD, source="bad.toml")
    found = {(p.field, p.line) for p in report.errors}
    assert found == {
        ("needs[2]", 1),                  # no object satisfies thirst
        ("questionnaires.likert", 3),     # a string where a boolean belongs
        ("objects[2].satisfies", 13),     # not a need of this study
        ("feedback.dot.thirst", 16),      # shares happy_arms with hunger: not differential
        ("end.window", 20),               # out of range
    }
    messages = " ".join(p.message for p in report.errors)
    assert "valid boolean" in messages and "not differential" in messages and "no object satisfies" in messages
    assert not report.ok and report.study is None


def test_likert_no_is_never_read_as_true():
    with pytest.raises(StudyError, match=r"questionnaires.likert: Input should be a valid boolean \(got 'no'\)"):
        parse_study('[questionnaires]\nlikert = "no"\n')
    assert parse_study("[questionnaires]\nlikert = false\n").questionnaires.likert is False


def test_strict_numbers_and_a_whole_number_where_a_number_belongs():
    assert parse_study("[policy]\nalpha = 1\n").policy.alpha == 1.0
    for text in ('[policy]\nalpha = "0.3"\n', "seed = 1.5\n", "seed = true\n"):
        assert not check_text(text).ok, text


def test_checks_of_a_broken_section_are_skipped_but_others_still_run():
    text = ('needs = "hunger"\n[feedback.dot]\nhunger = "happy_arms"\nthirst = "happy_arms"\ncuriosity = "antenna_wag"\n'
            '[[conditions]]\nname = "a"\nfeedback = "dot"\n[[conditions]]\nname = "a"\nfeedback = "nondot"\n')
    fields = {p.field for p in check_text(text).errors}
    assert fields == {"needs", "conditions[2].name"}  # the DOT check reads needs, so it waits for a valid list


def test_dot_sharing_is_fine_when_no_condition_uses_dot():
    text = ('[feedback.dot]\nhunger = "happy_arms"\nthirst = "happy_arms"\ncuriosity = "antenna_wag"\n'
            '[[conditions]]\nname = "nondot"\nfeedback = "nondot"\n')
    report = check_text(text)
    assert report.ok and [p.field for p in report.warnings] == ["conditions"]


# Training programmes of one condition (docs/programme.md's worked example): a clinic trains, it
# compares nothing, so the one-condition warning is right and is all there is.
ONE_CONDITION = {"memory-programme.toml", "memory-programme-grows.toml"}


def test_shipped_studies_are_clean():
    paths = sorted(STUDIES.glob("*.toml"))
    assert {path.name for path in paths} > ONE_CONDITION
    for path in paths:
        report = check_file(path)
        expected = ["conditions"] if path.name in ONE_CONDITION else []
        assert report.ok and [p.field for p in report.warnings] == expected, (path.name, report.errors, report.warnings)


# Object pictures ----------------------------------------------------------------------------

def _study_with_picture(folder: Path, image: str) -> Path:
    path = folder / "study.toml"
    path.write_text(OBJECTS.replace('satisfies = "curiosity"\n', f'satisfies = "curiosity"\nimage = "{image}"\n'))
    return path


@pytest.mark.parametrize("kind", ["PNG", "JPEG"])
def test_a_png_or_jpeg_picture_is_accepted(tmp_path, kind):
    (tmp_path / "objects").mkdir()
    Image.new("RGB", (64, 48), "orange").save(tmp_path / "objects" / "teddy.img", kind)
    study = check_file(_study_with_picture(tmp_path, "objects/teddy.img")).study
    assert study.objects[2].image == "objects/teddy.img"


@pytest.mark.parametrize("setup, image, fragment", [
    (None, "objects/none.png", "no picture at 'objects/none.png'"),
    ("text", "notes.png", "not a readable PNG or JPEG"),
    ("gif", "anim.gif", "is GIF; use a PNG or JPEG"),
    ("tiny", "tiny.png", "8x8 pixels"),
    ("huge", "huge.png", "bytes; at most 2000000"),
    (None, "/etc/passwd", "relative path inside the study's folder"),
    (None, "../x.png", "relative path inside the study's folder"),
])
def test_a_bad_picture_is_an_error_on_its_line(tmp_path, setup, image, fragment):
    if setup == "text":
        (tmp_path / image).write_text("hello")
    elif setup == "gif":
        Image.new("RGB", (64, 64)).save(tmp_path / image, "GIF")
    elif setup == "tiny":
        Image.new("RGB", (8, 8)).save(tmp_path / image)
    elif setup == "huge":
        (tmp_path / image).write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 2_000_001)
    report = check_file(_study_with_picture(tmp_path, image))
    [problem] = report.errors
    assert problem.field == "objects[3].image" and problem.line == 18 and fragment in problem.message


# Defaults written from the study ------------------------------------------------------------

def test_default_instructions_name_the_study_own_objects_and_needs():
    default = parse_study("")
    assert "hungry, thirsty or curious" in default.instructions()
    assert "the cookie, the drink or the teddy bear" in default.instructions()
    own = parse_study('needs = ["hunger", "play"]\n[motivation]\ndecay = { hunger = 0.01, play = 0.02 }\n'
                      '[feedback.dot]\nhunger = "happy_arms"\nplay = "antenna_wag"\n'
                      '[[objects]]\nid = "apple"\nlabel = "Apple"\nkey = "1"\nsatisfies = "hunger"\n'
                      '[[objects]]\nid = "ball"\nlabel = "Ball"\nkey = "2"\nsatisfies = "play"\n')
    text = own.instructions()
    assert "the apple or the ball" in text and "cookie" not in text and "teddy" not in text
    assert "hungry or in need of play" in text
    assert parse_study('[texts]\ninstructions = "Mine."\n').instructions() == "Mine."


# The command ---------------------------------------------------------------------------------

def test_cli_json_report_and_exit_status(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("BABBLELAB_DATABASE_URL", f"sqlite:///{tmp_path}/must-not-exist.sqlite")
    (tmp_path / "bad.toml").write_text(BAD)
    assert main(["study", "validate", "bad.toml", "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False and report["warnings"] == []
    assert {"field": "questionnaires.likert", "line": 3,
            "message": "Input should be a valid boolean (got 'no')"} in report["errors"]
    assert main(["study", "validate", str(STUDIES / "pilot-2023.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"ok": True, "errors": [], "warnings": []}
    assert main(["study", "validate", "bad.toml"]) == 1
    out = capsys.readouterr().out
    assert "bad.toml:3: questionnaires.likert: Input should be a valid boolean" in out
    assert "bad.toml: 5 errors, 0 warnings" in out
    assert main(["study", "validate", "absent.toml"]) == 1
    assert "no such study file" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == [tmp_path / "bad.toml"]  # no database, no var/ folder


def test_cli_schema_prints_the_json_schema(capsys):
    assert main(["study", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["title"] == "BabbleLab study file"
    assert schema["properties"]["questionnaires"]["$ref"].endswith("QuestionnairesSpec")


def test_the_default_study_keeps_the_text_and_fingerprint_of_0_1_0():
    from babblelab.study.config import _INSTRUCTIONS_0_1_0

    study = parse_study("")
    assert study.instructions() == _INSTRUCTIONS_0_1_0
    assert study.fingerprint() == parse_study('[texts]\ninstructions = """' + _INSTRUCTIONS_0_1_0 + '"""\n').fingerprint()
    assert study.fingerprint() != parse_study('[dataset]\nauthor = ["A. Person"]\n').fingerprint()


def test_a_perception_parameter_out_of_range_is_found_when_the_file_is_checked(tmp_path, capsys):
    """Not when a session first looks at an image: there, som.rows = 0 was an internal error."""
    study = tmp_path / "bad.toml"
    study.write_text((STUDIES / "heikkinen-2024.toml").read_text(encoding="utf-8")
                     + '\n[perception]\nkind = "sift"\n[perception.params]\n"som.rows" = 0\n', encoding="utf-8")
    assert main(["study", "validate", str(study)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith(": perception: perception parameter som.rows must be between 1 and 64, got 0")
    assert out[-1] == f"{study}: 1 error, 0 warnings"


def test_a_study_saved_with_a_byte_order_mark_reads_as_without_it(tmp_path):
    """Notepad's "UTF-8" puts U+FEFF first; TOML then called the first line not valid."""
    plain = (STUDIES / "heikkinen-2024.toml").read_text(encoding="utf-8")
    marked = tmp_path / "heikkinen-2024.toml"
    marked.write_bytes(b"\xef\xbb\xbf" + plain.encode("utf-8"))
    report, reference = check_file(marked), check_file(STUDIES / "heikkinen-2024.toml")
    assert report.ok and report.study == reference.study
    broken = tmp_path / "broken.toml"
    broken.write_bytes(b"\xef\xbb\xbf" + plain.replace("[end]", "[end", 1).encode("utf-8"))
    assert [p.line for p in check_file(broken).errors] == [plain.splitlines().index("[end]") + 1]
