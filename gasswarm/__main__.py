from gasswarm.cli import main

raise SystemExit(main())
