from snoop.cli import main

raise SystemExit(main())
