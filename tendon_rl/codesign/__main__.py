from tendon_rl.codesign.command import main

main()
