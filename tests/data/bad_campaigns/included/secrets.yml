password: hunter2
server: db.example.org
