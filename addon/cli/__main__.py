import sys

try:
    from . import main
except KeyboardInterrupt:       # Ctrl+C while Python starts: one line, as main() says it
    print("error: interrupted: nothing was written", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
