"""What every command's refusal looks like to a user, checked in one place."""


def one_line_exit_2(r, *needles) -> None:
    """``r`` (a typer CliRunner result) is one line starting ``error:``, naming each of
    ``needles``, exit code 2, no traceback."""
    assert r.exit_code == 2, r.output
    lines = [line for line in r.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    for n in needles:
        assert n in lines[0], lines[0]
    assert "Traceback" not in r.output
