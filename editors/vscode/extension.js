// The TR extension's client: starts `trc lsp` (or the command the settings
// trlang.server.command and trlang.server.args name) for every .tr file.
// Highlighting comes from syntaxes/tr.tmLanguage.json alone, without it.
"use strict";

const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("trlang");
  const server = {
    command: config.get("server.command", "trc"),
    args: config.get("server.args", ["lsp"]),
  };
  client = new LanguageClient(
    "trlang",
    "TR language server",
    { run: server, debug: server },
    { documentSelector: [{ scheme: "file", language: "tr" }, { scheme: "untitled", language: "tr" }] },
  );
  client.start();
  context.subscriptions.push(client);
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
