from wayex.cli import main

raise SystemExit(main())
