from madview.cli import main

raise SystemExit(main())
