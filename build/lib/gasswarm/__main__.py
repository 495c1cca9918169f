from gasswarm.bridge.cli import main

raise SystemExit(main())
