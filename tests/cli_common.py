"""Running the command line in-process, as the CLI tests do."""

from lindelta.cli import main


def run(capsys, argv):
    """``lindelta ARGV`` in this process: (exit status, stdout, stderr);
    argparse's exits are caught, and paths may be given as Path objects."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err
