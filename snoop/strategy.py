"""*Strategy*: the elimination loop (placeholder until the screening loop lands)."""


def add_screen_arguments(p):
    p.add_argument("paths", nargs="*")
    p.add_argument("--json", metavar="FILE")


def cmd_screen(args, console):
    raise NotImplementedError
