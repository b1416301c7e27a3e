from pbdcell.cli import main

raise SystemExit(main())
