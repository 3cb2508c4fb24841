// Starts `rtaa lsp` (or the command in the rtaa.server.command setting) for .mission files.
"use strict";
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const command = vscode.workspace.getConfiguration("rtaa").get("server.command", ["rtaa", "lsp"]);
  if (!Array.isArray(command) || command.length === 0) {
    return; // highlighting only
  }
  const server = { command: command[0], args: command.slice(1) };
  client = new LanguageClient(
    "rtaa",
    "rtaa mission language server",
    { run: server, debug: server },
    { documentSelector: [{ language: "mission" }] }
  );
  context.subscriptions.push({ dispose: () => client && client.stop() });
  return client.start().catch((err) => {
    vscode.window.showWarningMessage(
      `rtaa: cannot start the language server (${command.join(" ")}): ${err.message}. ` +
        "Install it with: pip install 'rtaa[lsp]'"
    );
  });
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
